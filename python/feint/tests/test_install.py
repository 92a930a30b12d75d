"""The install path of the README: a fresh virtual environment and one
``pip install ./python/feint`` (a normal, isolated build: pip fetches maturin
and the mujoco wheel into the build environment), then ``install_check.py``
from that environment's Python, under a virtual display for PettingZoo's
render_test. The Rust build reuses the checkout's target/ (the crates are the
ones the other tests built), so this takes a minute or two after them; set
FEINT_SKIP_INSTALL_TEST=1 to leave it out of a quick run (never under CI)."""

import os
import shutil
import subprocess
import sys
import tempfile
import unittest

from common import ROOT, Xvfb, require

SKIP = os.environ.get("FEINT_SKIP_INSTALL_TEST") == "1" and os.environ.get("CI") != "true"


@unittest.skipIf(SKIP, "FEINT_SKIP_INSTALL_TEST=1")
class Install(unittest.TestCase):
    def test_one_pip_install_in_a_fresh_venv_gives_the_package_and_the_feint_command(self):
        with tempfile.TemporaryDirectory(prefix="feint-install-") as tmp:
            venv = os.path.join(tmp, "venv")
            subprocess.run([sys.executable, "-m", "venv", venv], check=True)
            python = os.path.join(venv, "bin", "python")
            env = dict(os.environ, PIP_DISABLE_PIP_VERSION_CHECK="1")
            env.pop("PYTHONPATH", None)
            pip = subprocess.run(
                [python, "-m", "pip", "install", "-q", str(ROOT / "python" / "feint")],
                env=env,
                capture_output=True,
                text=True,
            )
            self.assertEqual(pip.returncode, 0, pip.stdout + pip.stderr)
            self.assertTrue(os.access(os.path.join(venv, "bin", "feint"), os.X_OK), "the feint console script")
            # Run from outside the checkout, so that `import feint` finds the install only.
            have_xvfb = shutil.which("Xvfb") is not None
            check = [python, str(ROOT / "python" / "feint" / "tests" / "install_check.py")]
            if have_xvfb:
                with Xvfb() as display:
                    out = subprocess.run(
                        [*check, "--render"], cwd=tmp, env=dict(env, DISPLAY=display), capture_output=True, text=True
                    )
            else:
                out = subprocess.run(check, cwd=tmp, env=env, capture_output=True, text=True)
            print(out.stdout, end="", file=sys.stderr)
            self.assertEqual(out.returncode, 0, out.stdout + out.stderr)
            self.assertIn("pettingzoo parallel_api_test: passed", out.stdout)
            self.assertIn("feint assets verify", out.stdout)
            require(have_xvfb, "no Xvfb here for render_test (apt-get install xvfb)")

if __name__ == "__main__":
    unittest.main()
