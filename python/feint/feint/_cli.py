"""The ``feint`` console script: runs the feint CLI that the build put in the
package (``feint/_bin/feint``, built from the same checkout as the extension)
with the MuJoCo library the package loads (the ``mujoco==3.17.0`` wheel's, or
``$FEINT_MUJOCO_LIBRARY``), found through ``LD_LIBRARY_PATH``."""

import os
import sys

from ._mujoco import library_path

BINARY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_bin", "feint")


def main() -> None:
    if not os.access(BINARY, os.X_OK):
        sys.exit(
            f"feint: error: no feint binary at {BINARY}: this install of the package has no CLI\n"
            "  fix: reinstall it with pip install ./python/feint (in a feint checkout), which builds it"
        )
    env = dict(os.environ)
    library = library_path()
    if library is not None:
        folder = os.path.dirname(os.path.abspath(library))
        env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (folder, env.get("LD_LIBRARY_PATH")) if p)
    # The CLI prints commands to paste with its argv[0] (or $FEINT_COMMAND): `feint ...`.
    os.execve(BINARY, ["feint", *sys.argv[1:]], env)


if __name__ == "__main__":
    main()
