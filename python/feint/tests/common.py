"""What the tests share: the four games, the repository root, the CLI binary."""

import os
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[3]
GAMES4 = ["you-shall-not-pass", "kick-and-defend", "sumo-humans", "sumo-ants"]


def feint_bin():
    """The feint CLI the Rust tests built (./x test sets FEINT_BIN)."""
    path = os.environ.get("FEINT_BIN") or str(ROOT / "target" / "release" / "feint")
    if not os.path.exists(path):
        raise RuntimeError(f"no feint binary at {path}; build it (cargo build --release -p feint) or set FEINT_BIN")
    return path


def require(have, why):
    """Skips a test without a part this machine lacks, except under CI=true (./x test
    installs the parts there), where the missing part is a failure."""
    import unittest

    if have:
        return
    if os.environ.get("CI") == "true":
        raise AssertionError(f"{why}, and CI=true: CI must have it")
    raise unittest.SkipTest(why)


class Xvfb:
    """A virtual X display for the duration of a ``with`` block (sets ``$DISPLAY``)."""

    def __enter__(self):
        import shutil
        import subprocess

        require(shutil.which("Xvfb"), "no Xvfb here (apt-get install xvfb)")
        read, write = os.pipe()
        self.proc = subprocess.Popen(
            ["Xvfb", "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
            pass_fds=(write,),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(write)
        with os.fdopen(read) as f:
            number = f.readline().strip()  # Xvfb writes the display number once it accepts clients
        if not number:
            self.proc.kill()
            raise RuntimeError("Xvfb did not start")
        self.old = os.environ.get("DISPLAY")
        os.environ["DISPLAY"] = f":{number}"
        return os.environ["DISPLAY"]

    def __exit__(self, *exc):
        if self.old is None:
            os.environ.pop("DISPLAY", None)
        else:
            os.environ["DISPLAY"] = self.old
        self.proc.terminate()
        self.proc.wait(timeout=30)
