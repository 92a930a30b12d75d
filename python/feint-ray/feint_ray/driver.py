"""Run a feint experiment's training runs as Ray tasks.

The experiment is the one `feint experiment SPEC --out DIR` runs locally: the
same spec, the same run folders, the same report. This driver asks feint for
the runs and their `feint attack` commands (`--print-commands --json`), turns
every run that is not yet trained into one Ray task that runs that command on
a worker, and brings the run folders back into DIR: either the workers write
DIR directly (``--storage shared``: a filesystem every node mounts at the same
path) or each task gets the run folder as it stands, trains it in a scratch
folder of its own and returns it (``--storage return``). Re-running resumes
unfinished runs and skips finished ones. A run that plays another (a spec's
retraining plays its adversary, an attack on a retrained victim plays that
victim: the run's ``after``) starts once that one is trained; with the
``return`` storage its task also gets that run's folder, as ``deps/NAME`` of
its scratch folder. When every run is trained, the driver runs `feint
experiment` locally once more, which evaluates each run (the suite, or a
retraining's robustness checks) and trains nothing; `feint report DIR` then
works unchanged.
"""

from __future__ import annotations

import argparse
import fcntl
import io
import json
import os
import shlex
import socket
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

LOCK_FILE = ".feint.lock"  # feint's folder lock (an flock, as Rust's File::lock)
RUN_MARKER = ".feint-run"
KEEP = {LOCK_FILE, RUN_MARKER}


def check_feint(feint: list[str]) -> None:
    """Exits with the fix unless the feint command runs."""
    fix = "  fix: pass --feint PATH (the feint binary; ./x builds target/release/feint), or set FEINT_BIN"
    try:
        done = subprocess.run(feint + ["--version"], capture_output=True, text=True)
    except OSError as e:
        sys.exit(f"error: cannot run the feint command `{shlex.join(feint)}`: {e.strerror}\n{fix}")
    if done.returncode != 0:
        sys.exit(f"error: `{shlex.join(feint + ['--version'])}` failed:\n{done.stderr.strip()}\n{fix}")


def check_cluster(address: str, timeout: float) -> None:
    """Exits with the fix unless a Ray driver can connect to the head at
    `address` within `timeout` seconds: the port must answer, and a trial
    connection (in a child process, so a hang cannot hold this one) must
    succeed."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        sys.exit(f"error: --address {address}: give the Ray head as HOST:PORT, e.g. 10.0.0.1:6379")
    fix = (f"  fix: start the head there (`ray start --head --port {port}`, see docs/RAY.md), check --address, "
           "and give this machine the cluster's token (RAY_AUTH_TOKEN_PATH)")
    try:
        socket.create_connection((host, int(port)), timeout=min(timeout, 10)).close()
    except OSError as e:
        sys.exit(f"error: cannot reach the Ray head at {address}: {e}\n{fix}")
    probe = ("import ray, sys; ray.init(address=sys.argv[1], logging_level='ERROR', log_to_driver=False); "
             "ray.shutdown()")
    try:
        done = subprocess.run([sys.executable, "-c", probe, address], capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        sys.exit(f"error: {address} answers, but a Ray driver could not connect within {timeout:.0f} s "
                 f"(not a Ray head, or one that wants a token this machine lacks?)\n{fix}")
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
        sys.exit(f"error: cannot connect to the Ray cluster at {address}: {last}\n{fix}")


def feint_runs(feint: list[str], spec: Path, out: Path) -> list[dict]:
    """The experiment's runs, from `feint experiment --print-commands --json`."""
    cmd = feint + ["experiment", str(spec), "--out", str(out), "--print-commands", "--json"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"error: `{shlex.join(cmd)}` failed:\n{done.stderr.strip()}")
    return [json.loads(line) for line in done.stdout.splitlines() if line.strip()]


def lock_folder(folder: Path):
    """Takes feint's lock on an experiment or run folder; returns the open file
    holding it (closing it releases the lock)."""
    folder.mkdir(parents=True, exist_ok=True)
    f = open(folder / LOCK_FILE, "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        pid = f.read().strip() or "unknown"
        f.close()
        sys.exit(f"error: {folder} is being written by another feint process (pid {pid})\n"
                 "  fix: wait for it to finish, stop it, or choose another folder")
    f.seek(0)
    f.truncate()
    f.write(str(os.getpid()))
    f.flush()
    return f


def pack(folder: Path) -> bytes:
    """A run folder as an uncompressed tar (without its lock file)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        if folder.is_dir():
            for p in sorted(folder.iterdir()):
                if p.is_file() and p.name != LOCK_FILE:
                    tar.add(p, arcname=p.name)
    return buf.getvalue()


def unpack(data: bytes, folder: Path) -> None:
    """Replaces the files of run folder `folder` with those of the tar `data`,
    each by an atomic rename, `checkpoint.json` (which names the weights file)
    last, then removes files the run no longer has. An interruption leaves
    the old checkpoint or the new one, never a mix."""
    incoming = Path(tempfile.mkdtemp(prefix=f".{folder.name}.incoming-", dir=folder.parent))
    try:
        with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
            tar.extractall(incoming, filter="data")
        names = sorted(p.name for p in incoming.iterdir())
        names.sort(key=lambda n: n == "checkpoint.json")
        for name in names:
            os.replace(incoming / name, folder / name)
        for p in folder.iterdir():
            if p.is_file() and p.name not in names and p.name not in KEEP:
                p.unlink()
    finally:
        for p in incoming.iterdir():
            p.unlink()
        incoming.rmdir()


def rewrite(argv: list[str], flag: str, value: str) -> list[str]:
    """argv with the value after `flag` replaced."""
    i = argv.index(flag)
    return argv[: i + 1] + [value] + argv[i + 2:]


def train_run(feint: list[str], argv: list[str], env: dict, config_text: str | None, run_tar: bytes | None,
              deps: dict[str, tuple[str, bytes]] | None = None) -> dict:
    """The Ray task: runs one `feint attack` or `feint retrain` on this node.
    With `run_tar` (the ``return`` storage) it trains a copy of the run folder
    in a scratch folder and returns it, also when training fails, so no
    finished update is lost; `deps` (name → (folder on the driver, its tar))
    are the runs it plays, unpacked to ``deps/NAME`` there and named so in
    argv (a relative path, the same on every node, as a resume checks)."""
    import ray

    started = time.time()
    node = ray.util.get_node_ip_address()
    scratch = None
    if run_tar is not None:
        scratch = Path(tempfile.mkdtemp(prefix="feint-ray-"))
        (scratch / "config.toml").write_text(config_text)
        run = scratch / "run"
        run.mkdir()
        with tarfile.open(fileobj=io.BytesIO(run_tar), mode="r") as tar:
            tar.extractall(run, filter="data")
        for name, (folder, data) in (deps or {}).items():
            (scratch / "deps" / name).mkdir(parents=True)
            with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
                tar.extractall(scratch / "deps" / name, filter="data")
            argv = [a.replace(f"run:{folder}", f"run:deps/{name}") for a in argv]
        argv = rewrite(rewrite(argv, "--config", str(scratch / "config.toml")), "--out", str(run))
    proc = subprocess.run(feint + argv, capture_output=True, text=True, env={**os.environ, **env}, cwd=scratch)
    result = {
        "node": node,
        "returncode": proc.returncode,
        "log": proc.stdout + proc.stderr,
        "seconds": time.time() - started,
        "files": None,
    }
    if scratch is not None:
        result["files"] = pack(scratch / "run")
        subprocess.run(["rm", "-rf", str(scratch)], check=False)
    return result


def parse_args(args: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="feint-ray",
        description=__doc__.split("\n\n")[0],
        epilog="Example: feint-ray docs/results/ysnp-objectives/experiment.toml --out /shared/exp "
               "--address 10.0.0.1:6379 --storage shared --cpus-per-run 4. "
               "See docs/RAY.md for setting up a cluster (token, addresses, assets).",
    )
    p.add_argument("spec", type=Path, help="the experiment spec (TOML), as for `feint experiment`")
    p.add_argument("--out", type=Path, required=True, help="the experiment folder (on the driver's machine)")
    p.add_argument("--address", required=True, help="the Ray head, HOST:PORT")
    p.add_argument("--feint", default=os.environ.get("FEINT_BIN", "feint"),
                   help="the feint command on the driver (default: $FEINT_BIN or `feint` on PATH)")
    p.add_argument("--worker-feint", help="the feint command on the workers (default: the same as --feint)")
    p.add_argument("--worker-assets", help="FEINT_ASSETS on the workers: their copy of the upstream data "
                                           "(default: the workers' own setting or cache)")
    p.add_argument("--storage", choices=["shared", "return"], default="return",
                   help="shared: every node sees --out at the same path and workers write it; return: each "
                        "task gets its run folder and returns it (default)")
    p.add_argument("--cpus-per-run", type=int, default=1,
                   help="CPUs each run reserves and trains on (feint attack --threads; results do not depend on it)")
    p.add_argument("--resources", type=json.loads, default={},
                   help='extra Ray resources each run needs, as JSON, e.g. \'{"feint": 1}\' to use only nodes '
                        "started with that custom resource")
    p.add_argument("--connect-timeout", type=float, default=60.0,
                   help="seconds to wait for the cluster to accept this driver (default 60)")
    p.add_argument("--no-evaluate", action="store_true",
                   help="only train; `feint experiment SPEC --out DIR` evaluates later")
    return p.parse_args(args)


def main(args: list[str] | None = None) -> int:
    a = parse_args(args)
    import ray

    feint = shlex.split(a.feint)
    worker_feint = shlex.split(a.worker_feint) if a.worker_feint else feint
    out = a.out.resolve()
    # Everything that can fail before the cluster takes the work, before anything is written.
    check_feint(feint)
    check_cluster(a.address, a.connect_timeout)
    runs = feint_runs(feint, a.spec, out)
    env = {"FEINT_ASSETS": a.worker_assets} if a.worker_assets else {}
    todo = [r for r in runs if r["state"] != "complete"]
    print(f"experiment {out}: {len(runs)} runs, {len(runs) - len(todo)} already trained, "
          f"{len(todo)} to train on the Ray cluster at {a.address} ({a.storage} storage)", flush=True)
    failed = []
    if todo:
        held = lock_folder(out)
        ray.init(address=a.address, logging_level="WARNING", log_to_driver=False)
        # Workers need Ray and feint, not this package: the task travels by value.
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
        task = ray.remote(train_run).options(num_cpus=a.cpus_per_run, resources=a.resources, max_retries=0)
        by_name = {r["run"]: r for r in runs}
        trained = {r["run"] for r in runs if r["state"] == "complete"}
        waiting = list(todo)
        pending = {}
        logs = out / "ray-logs"
        logs.mkdir(exist_ok=True)

        def submit_ready():
            """Starts every waiting run whose `after` is trained; fails those whose `after` failed."""
            for r in list(waiting):
                after = r.get("after")
                if after in failed:
                    waiting.remove(r)
                    failed.append(r["run"])
                    print(f"  {r['run']}: not started, the run it plays ({after}) failed", flush=True)
                    continue
                if after is not None and after not in trained:
                    continue
                waiting.remove(r)
                argv = r["argv"] + ["--threads", str(a.cpus_per_run)]
                if a.storage == "shared":
                    ref = task.remote(worker_feint, argv, env, None, None)
                else:
                    config = Path(argv[argv.index("--config") + 1]).read_text()
                    deps = {} if after is None else {after: (by_name[after]["out"], pack(Path(by_name[after]["out"])))}
                    ref = task.remote(worker_feint, argv, env, config, pack(Path(r["out"])), deps)
                pending[ref] = r
                verb = "resuming" if r["state"] == "partial" else "training"
                print(f"  {verb} {r['run']}", flush=True)

        submit_ready()
        while pending:
            [ref], _ = ray.wait(list(pending), num_returns=1)
            r = pending.pop(ref)
            try:
                res = ray.get(ref)
            except Exception as e:  # the task itself died (node lost, ...)
                failed.append(r["run"])
                print(f"  {r['run']}: the Ray task failed: {e}", flush=True)
                submit_ready()
                continue
            if res["files"] is not None:
                lock = lock_folder(Path(r["out"]))
                unpack(res["files"], Path(r["out"]))
                lock.close()
            (logs / f"{r['run']}.log").write_text(res["log"])
            done = len(todo) - len(pending) - len(waiting)
            if res["returncode"] == 0:
                trained.add(r["run"])
                print(f"  [{done}/{len(todo)}] {r['run']}: trained on node {res['node']} in "
                      f"{res['seconds']:.0f} s", flush=True)
            else:
                failed.append(r["run"])
                tail = "\n      ".join(res["log"].strip().splitlines()[-5:])
                print(f"  [{done}/{len(todo)}] {r['run']}: feint failed on node {res['node']} "
                      f"(exit {res['returncode']}; log in {logs / (r['run'] + '.log')}):\n      {tail}", flush=True)
            submit_ready()
        ray.shutdown()
        held.close()
    if failed:
        print(f"error: {len(failed)} runs failed: {', '.join(failed)}\n"
              "  fix: see their logs; running this command again resumes them from their last checkpoint",
              file=sys.stderr)
        return 1
    if a.no_evaluate:
        print(f"all runs trained; evaluate them with `{shlex.join(feint + ['experiment', str(a.spec), '--out', str(out)])}`")
        return 0
    print("all runs trained; evaluating them here with the suite", flush=True)
    return subprocess.run(feint + ["experiment", str(a.spec), "--out", str(out)]).returncode


if __name__ == "__main__":
    sys.exit(main())
