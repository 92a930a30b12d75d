"""The Ray driver's refusals, before anything is written: a feint command
that does not run, an --address where nothing listens, and one that answers
but is no Ray head (a connection that would hang). No cluster is started."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import threading
import unittest
from pathlib import Path


# Under CI nothing skips: a missing FEINT_BIN fails the tests that need it.
NEEDS_FEINT = unittest.skipUnless(os.environ.get("FEINT_BIN") or os.environ.get("CI") == "true",
                                  "needs FEINT_BIN (./x test sets it)")


def driver(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "feint_ray", *args], capture_output=True, text=True, timeout=120)


class DriverErrors(unittest.TestCase):
    def setUp(self):
        self.tmp = Path(tempfile.mkdtemp(prefix="feint-ray-errors-"))
        self.spec = self.tmp / "spec.toml"
        self.spec.write_text('games = ["you-shall-not-pass"]\nobjectives = ["own-reward"]\nseeds = [0]\nsteps = [256]\n')
        self.out = self.tmp / "exp"
        self.feint = os.environ.get("FEINT_BIN", "FEINT_BIN is not set")

    def tearDown(self):
        subprocess.run(["rm", "-rf", str(self.tmp)])

    def refused(self, done: subprocess.CompletedProcess, *words: str) -> None:
        self.assertNotEqual(done.returncode, 0, done.stdout + done.stderr)
        self.assertNotIn("Traceback", done.stderr)
        for w in words:
            self.assertIn(w, done.stderr)
        self.assertIn("fix:", done.stderr)
        self.assertFalse(self.out.exists(), "nothing written before the cluster is reached")

    def test_a_missing_feint_is_named(self):
        done = driver(str(self.spec), "--out", str(self.out), "--address", "127.0.0.1:1",
                      "--feint", str(self.tmp / "no-such-feint"))
        self.refused(done, "cannot run the feint command", "no-such-feint")

    @NEEDS_FEINT
    def test_an_address_where_nothing_listens_is_named(self):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        done = driver(str(self.spec), "--out", str(self.out), "--address", f"127.0.0.1:{port}", "--feint", self.feint)
        self.refused(done, f"cannot reach the Ray head at 127.0.0.1:{port}")

    @NEEDS_FEINT
    def test_an_address_that_is_no_ray_head_times_out(self):
        server = socket.socket()
        server.bind(("127.0.0.1", 0))
        server.listen(8)
        port = server.getsockname()[1]
        held = []
        stop = threading.Event()

        def accept():
            server.settimeout(0.2)
            while not stop.is_set():
                try:
                    held.append(server.accept()[0])  # accepted, never answered
                except OSError:
                    pass

        t = threading.Thread(target=accept, daemon=True)
        t.start()
        try:
            done = driver(str(self.spec), "--out", str(self.out), "--address", f"127.0.0.1:{port}",
                          "--feint", self.feint, "--connect-timeout", "5")
        finally:
            stop.set()
            t.join()
            for c in held:
                c.close()
            server.close()
        self.refused(done, f"127.0.0.1:{port}")


if __name__ == "__main__":
    unittest.main()
