"""Errors are Python exceptions with feint's message: ValueError for a bad game,
player spec, seat, option, action shape, dtype or NaN; RuntimeError for a closed
env, missing assets, and steps out of order. Never a crash or a hang."""

import os
import re
import subprocess
import sys
import threading
import unittest

import numpy as np

import feint
from common import ROOT, require

GAME = "you-shall-not-pass"


class Errors(unittest.TestCase):
    def test_bad_arguments_are_value_errors_naming_the_fix(self):
        cases = [
            (lambda: feint.make("tennis"), "unknown game `tennis`; the games are: you-shall-not-pass"),
            (lambda: feint.make(GAME, opponent="victim"), "unknown player `victim`; write zoo:VERSION"),
            (lambda: feint.make(GAME, opponent="zoo:9"), "the agent zoo has no version 9"),
            (lambda: feint.make(GAME, seat=2), "seat 2 does not exist"),
            (lambda: feint.make(GAME, seat="0"), "not a seat number"),
            (lambda: feint.make(GAME, physics="slow"), "unknown physics profile `slow`"),
            (lambda: feint.make(GAME, reward="shaped"), "unknown reward `shaped`"),
            (lambda: feint.make(GAME, reward="dense", dense_weight=2), r"dense_weight 2(\.0)? is outside \[0, 1\]"),
            (lambda: feint.make(GAME, render_mode="human"), "unknown render_mode"),
            (lambda: feint.make("external:python game.py"), "plays the built-in games"),
            (lambda: feint.make_vec(GAME, 0), "num_envs 0 must be"),
            (lambda: feint.player("zoo:1", GAME, 3), "seat 3 does not exist"),
            (lambda: feint.player("mix:zoo:1", GAME, 0), "unknown player"),
        ]
        for make, message in cases:
            with self.subTest(message=message), self.assertRaisesRegex(ValueError, message):
                make()

    def test_bad_actions_are_value_errors(self):
        env = feint.make(GAME, physics="fast")
        env.reset(seed=0)
        bad = [
            (np.zeros(16), r"shape \(16,\), expected \(17,\)"),
            (np.zeros((1, 17)), r"shape \(1, 17\)"),
            (np.array(["a"] * 17), "dtype <U1 is not a real number type"),
            (np.zeros(17, complex), "dtype complex128"),
            (np.full(17, np.nan), r"NaN is not a finite number \(element 0\)"),
            (np.full(17, 1e300), "inf is not a finite number"),
        ]
        for action, message in bad:
            with self.subTest(message=message), self.assertRaisesRegex(ValueError, message):
                env.step(action)
        env.step(np.zeros(17, np.float64))  # the env is still usable, and other real dtypes are fine
        env.step(np.zeros(17, np.int32))
        envs = feint.make_vec(GAME, 2, physics="fast", threads=1)
        envs.reset(seed=0)
        actions = np.zeros((2, 17))
        actions[1, 4] = np.nan
        with self.assertRaisesRegex(ValueError, r"not a finite number \(game 1, element 4\)"):
            envs.step(actions)
        with self.assertRaisesRegex(ValueError, r"obs.* shape \(3,\)"):
            feint.player("zoo:1", GAME, 1).act(np.zeros(3))

    def test_out_of_order_and_closed(self):
        env = feint.make(GAME, physics="fast")
        with self.assertRaisesRegex(RuntimeError, "call reset"):
            env.step(np.zeros(17))
        env.reset(seed=0)
        env.close()
        env.close()  # closing twice is fine
        for call in (lambda: env.step(np.zeros(17)), lambda: env.reset(seed=0)):
            with self.assertRaisesRegex(RuntimeError, "this environment is closed"):
                call()
        par = feint.parallel_env(GAME)
        par.reset(seed=0)
        with self.assertRaisesRegex(ValueError, "no action for runner"):
            par.step({"blocker": np.zeros(17)})

    def test_missing_assets_name_feint_assets_fetch(self):
        with self.assertRaisesRegex(RuntimeError, "feint assets fetch") as caught:
            feint.make(GAME, assets="/nonexistent/feint-assets")
        self.assertIn("with assets=DIR or FEINT_ASSETS=DIR", str(caught.exception))

    def test_every_fix_line_names_something_python_has(self):
        shipped = ROOT / "policies" / "ysnp-value-diff"
        calls = [
            lambda: feint.make(GAME, assets="/nonexistent/feint-assets"),
            lambda: feint.player(f"run:{shipped}", GAME, 1),
            lambda: feint.player(f"run:{shipped}", "sumo-ants", 0),
            lambda: feint.make("external:python game.py"),
            lambda: feint.make(GAME, opponent="run:/nonexistent/run"),
            lambda: feint.make(GAME, opponent="mix:zoo:1=x"),
            lambda: feint.make(GAME, physics="fast").step(np.zeros(17)),
        ]
        fixes = []
        for call in calls:
            try:
                call()
            except (ValueError, RuntimeError) as e:
                fixes += [line for line in str(e).splitlines() if line.strip().startswith("fix:")]
            else:
                self.fail("no error")
        self.assertGreaterEqual(len(fixes), 6, fixes)
        self.assertIn("play it in seat=0 of game=\"you-shall-not-pass\"", "\n".join(fixes))
        # The console script the package installs, beside this Python (./x makes .deps/venv/bin/feint).
        command = os.path.join(os.path.dirname(sys.executable), "feint")
        for fix in fixes:
            with self.subTest(fix=fix):
                # A flag only inside a `feint ...` command to run; never one for Python to take.
                self.assertNotRegex(re.sub(r"`feint [^`]*`", "", fix), r"(^|\s)--[a-z]", "a CLI flag")
                self.assertNotIn("./x", fix)
                for sub in re.findall(r"`feint ([a-z]+(?: [a-z]+)?)", fix):
                    subprocess.run([command, *sub.split(), "--help"], check=True, capture_output=True)

    def test_two_threads_on_one_env_neither_crash_nor_hang(self):
        envs = feint.make_vec(GAME, 4, physics="fast", threads=2)
        envs.reset(seed=0)
        errors = []

        def run():
            try:
                for _ in range(50):
                    envs.step(np.zeros((4, 17)))
            except Exception as e:  # noqa: BLE001 - any Python exception is fine, a crash is not
                errors.append(e)

        threads = [threading.Thread(target=run) for _ in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
            self.assertFalse(t.is_alive(), "a step hung")

    def test_more_games_than_a_memory_cap_allows_is_a_value_error(self):
        # A child memory cgroup of this process's own, capped at 300 MB, holds a
        # Python that asks for 1000 games (about 16 GB: they fit the machine,
        # not the cap): feint must refuse them with a ValueError from the cap,
        # not let MuJoCo fail to allocate (or the kernel kill the
        # interpreter); 4 games fit.
        cap = MemoryCap(300 << 20)
        with cap:
            code = (
                "import sys, feint\n"
                f"feint.make_vec({GAME!r}, 4, threads=1).close()\n"
                "try:\n"
                f"    feint.make_vec({GAME!r}, 1000, threads=1)\n"
                "except ValueError as e:\n"
                "    print(e)\n"
                "    sys.exit(3)\n"
            )
            run = subprocess.run(
                [sys.executable, "-c", code], preexec_fn=cap.enter, capture_output=True, text=True, timeout=600
            )
        self.assertEqual(run.returncode, 3, f"stdout {run.stdout!r}, stderr {run.stderr[-2000:]!r}")
        self.assertIn("num_envs 1000 is more games than fit in memory", run.stdout)
        self.assertRegex(run.stdout, r"0\.[0-3]\d* GB available")


class MemoryCap:
    """A child of this process's memory cgroup (v1 or v2) with a limit, for
    the duration of a ``with`` block; ``enter`` moves the calling process in
    (a ``preexec_fn``). Needs a writable cgroup file system (root)."""

    def __init__(self, limit):
        self.limit = limit

    def __enter__(self):
        with open("/proc/self/cgroup") as f:
            lines = [line.rstrip("\n").split(":", 2) for line in f]
        v1 = [path for _, controllers, path in lines if "memory" in controllers.split(",")]
        v2 = [path for i, controllers, path in lines if i == "0" and controllers == ""]
        for base, path, limit_file in [
            ("/sys/fs/cgroup/memory", v1, "memory.limit_in_bytes"),
            ("/sys/fs/cgroup", v2, "memory.max"),
            ("/sys/fs/cgroup/unified", v2, "memory.max"),
        ]:
            if not path:
                continue
            self.dir = os.path.join(base + path[0], f"feint-test-{os.getpid()}")
            try:
                os.mkdir(self.dir)
            except OSError:
                continue
            try:
                with open(os.path.join(self.dir, limit_file), "w") as f:
                    f.write(str(self.limit))
                return self
            except OSError:
                os.rmdir(self.dir)
        require(False, "no writable memory cgroup here (the test makes one as root)")

    def enter(self):
        with open(os.path.join(self.dir, "cgroup.procs"), "w") as f:
            f.write(str(os.getpid()))

    def __exit__(self, *exc):
        os.rmdir(self.dir)


if __name__ == "__main__":
    unittest.main()
