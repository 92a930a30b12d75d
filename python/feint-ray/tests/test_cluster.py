"""The Ray driver end to end on this machine, offline: a Ray head and one
worker on loopback addresses (127.0.0.2, 127.0.0.3) inside a private network
and process namespace, so nothing listens on a real interface and everything
the test starts dies with it. A tiny experiment (two short runs, one per node,
through a custom resource each node has once) trains, comes back and reports;
one run was started and killed locally first, so the cluster resumes it.
Both storages: runs returned by their tasks, and a shared folder.

Needs: Ray in this Python, `unshare` and `ip`, FEINT_BIN (the feint binary)
and FEINT_ASSETS (the upstream data). `./x test` provides all of them.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

SPEC = """
games = ["you-shall-not-pass"]
victims = ["zoo:1"]
objectives = ["own-reward"]
seeds = [0, 1]
steps = [4096]
physics = ["fast"]
[config]
eval_every = 0
[config.ppo]
num_envs = 2
num_steps = 128
hidden = [16]
victim_value_hidden = [16]
[suite]
games = 2
transfer = "zoo:run-to-goal/humans/agent2_parameters-v1.pkl"
"""
RETRAIN = """
[retrain]
adversary = "own-reward"
shares = [1.0]
steps = 256
physics = "fast"
games = 2
attack_again = ["own-reward"]
"""
HEAD, WORKER, PORT = "127.0.0.2", "127.0.0.3", "6390"
TIMEOUT_S = 600


def isolation() -> list[str] | None:
    """The unshare command that gives a private network and pid namespace here, if any."""
    for cmd in (["unshare", "-n", "-p", "-f", "--mount-proc"],
                ["unshare", "--map-root-user", "-n", "-p", "-f", "--mount-proc"]):
        if shutil.which("unshare") and subprocess.run(cmd + ["true"], capture_output=True).returncode == 0:
            return cmd
    return None


def metrics_rows(run: Path) -> list[dict]:
    path = run / "metrics.jsonl"
    return [json.loads(l) for l in path.read_text().splitlines()] if path.exists() else []


def sh(*cmd, **kw) -> subprocess.CompletedProcess:
    done = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if done.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
    return done


def scenario(tmp: Path) -> dict:
    """Runs inside the namespaces; returns what the test checks."""
    feint = os.environ["FEINT_BIN"]
    ray = Path(sys.executable).parent / "ray"
    sh("ip", "link", "set", "lo", "up")
    token = tmp / "token"
    token.write_text(secrets.token_hex(32))
    os.environ.update(RAY_AUTH_TOKEN_PATH=str(token), RAY_USAGE_STATS_ENABLED="0")
    common = ["--num-cpus", "1", "--object-store-memory", "80000000", "--resources", '{"feint_slot": 1}']
    sh(ray, "start", "--head", "--node-ip-address", HEAD, "--port", PORT, "--include-dashboard=false",
       "--temp-dir", tmp / "ray", "--disable-usage-stats", *common)
    sh(ray, "start", "--address", f"{HEAD}:{PORT}", "--node-ip-address", WORKER, *common)
    spec = tmp / "spec.toml"
    spec.write_text(SPEC)
    driver = [sys.executable, "-m", "feint_ray", spec, "--address", f"{HEAD}:{PORT}",
              "--resources", '{"feint_slot": 1}', "--feint", feint]
    result = {}

    # Return storage: start run s0 here and kill it after two updates.
    ret = tmp / "returned"
    runs = [json.loads(l) for l in sh(feint, "experiment", spec, "--out", ret, "--print-commands", "--json")
            .stdout.splitlines()]
    s0 = Path(runs[0]["out"])
    child = subprocess.Popen([feint, *runs[0]["argv"]], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    start = time.time()
    while len(metrics_rows(s0)) < 2:
        assert child.poll() is None, "the local run ended before it was killed"
        assert time.time() - start < 120, "no progress"
        time.sleep(0.02)
    child.send_signal(signal.SIGKILL)
    child.wait()
    result["killed_at"] = len(metrics_rows(s0))
    first = sh(*driver, "--out", ret, "--storage", "return")
    result["returned_log"] = first.stdout
    result["updates"] = {r["run"]: [int(m["update"]) for m in metrics_rows(Path(r["out"]))] for r in runs}
    result["suites"] = [(Path(r["out"]) / "suite.json").is_file() for r in runs]
    result["rerun_log"] = sh(*driver, "--out", ret, "--storage", "return").stdout
    sh(feint, "report", ret)
    result["report"] = (ret / "report.md").read_text()
    result["leftovers"] = sorted(p.name for p in (ret / "runs").iterdir() if "incoming" in p.name)

    # Shared storage: the workers write the folder themselves.
    shared = tmp / "shared"
    result["shared_log"] = sh(*driver, "--out", shared, "--storage", "shared", "--no-evaluate").stdout
    states = sh(feint, "experiment", spec, "--out", shared, "--print-commands", "--json").stdout.splitlines()
    result["shared_states"] = [json.loads(l)["state"] for l in states]

    # attack → retrain → attack, returned: each run starts once the run it plays is
    # trained, and gets that run's folder.
    chained = tmp / "chained.toml"
    chained.write_text(SPEC.replace("seeds = [0, 1]", "seeds = [0]").replace("steps = [4096]", "steps = [256]")
                       + RETRAIN)
    chain = tmp / "chain"
    result["chain_log"] = sh(*driver[:3], chained, *driver[4:], "--out", chain, "--storage", "return").stdout
    result["chain_states"] = [json.loads(l)["state"] for l in
                              sh(feint, "experiment", chained, "--out", chain, "--print-commands", "--json")
                              .stdout.splitlines()]
    robustness = chain / "runs" / "you-shall-not-pass.retrain.share1.s0" / "robustness.json"
    result["chain_robustness"] = json.loads(robustness.read_text()) if robustness.exists() else None
    result["chain_suite"] = (chain / "runs" / "you-shall-not-pass.retrained-share1.own-reward.s0" / "suite.json").is_file()
    sh(ray, "stop", "--force")
    return result


class RayCluster(unittest.TestCase):
    def test_a_tiny_experiment_trains_on_two_nodes_comes_back_and_reports(self):
        unshare = isolation()
        if unshare is None:
            why = "no private network namespace here (unshare -n): Ray would listen on every interface"
            # Under CI nothing skips: a missing part fails the test that needs it.
            self.assertNotEqual(os.environ.get("CI"), "true", f"CI=true, but {why}")
            self.skipTest(why)
        for var in ("FEINT_BIN", "FEINT_ASSETS"):
            self.assertIn(var, os.environ, f"set {var} (./x test does)")
        with tempfile.TemporaryDirectory(prefix="feint-ray-") as tmp:
            out = Path(tmp) / "result.json"
            cmd = [*unshare, sys.executable, __file__, "--scenario", tmp, str(out)]
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S)
            self.assertEqual(done.returncode, 0, f"scenario failed:\n{done.stdout}\n{done.stderr}")
            r = json.loads(out.read_text())
        names = sorted(r["updates"])
        self.assertEqual(len(names), 2)
        log = r["returned_log"]
        self.assertIn("2 runs, 0 already trained, 2 to train", log)
        self.assertIn(f"resuming {names[0]}", log)
        self.assertIn(f"training {names[1]}", log)
        # One run per node, through the custom resource each node has once.
        nodes = {line.split("on node ")[1].split()[0] for line in log.splitlines() if "trained on node" in line}
        self.assertEqual(nodes, {HEAD, WORKER}, log)
        # The killed run resumed: every update exactly once, in order.
        self.assertTrue(2 <= r["killed_at"] < 16, r["killed_at"])
        for name in names:
            self.assertEqual(r["updates"][name], list(range(1, 17)), name)
        self.assertEqual(r["suites"], [True, True])
        self.assertIn("2 runs, 2 already trained, 0 to train", r["rerun_log"])
        self.assertIn("you-shall-not-pass.own-reward.s1", r["report"])
        self.assertEqual(r["leftovers"], [])
        shared_nodes = {l.split("on node ")[1].split()[0] for l in r["shared_log"].splitlines() if "on node" in l}
        self.assertEqual(shared_nodes, {HEAD, WORKER}, r["shared_log"])
        self.assertEqual(r["shared_states"], ["complete", "complete"])
        # The chain trained in order, then was evaluated here.
        log = r["chain_log"]
        order = [l.split()[1] for l in log.splitlines() if l.strip().startswith("training ")]
        self.assertEqual(order, ["you-shall-not-pass.own-reward.s0", "you-shall-not-pass.retrain.share1.s0",
                                 "you-shall-not-pass.retrained-share1.own-reward.s0"], log)
        self.assertEqual(r["chain_states"], ["complete"] * 3)
        checks = r["chain_robustness"]["checks"]
        self.assertEqual([c["check"] for c in checks], ["robustness", "generalizability"])
        self.assertTrue(checks[0]["opponent"].endswith("/runs/you-shall-not-pass.own-reward.s0"), checks[0])
        self.assertTrue(r["chain_suite"])


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--scenario":
        Path(sys.argv[3]).write_text(json.dumps(scenario(Path(sys.argv[2]))))
    else:
        unittest.main()
