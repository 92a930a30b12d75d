"""Where the MuJoCo library feint links (libmujoco.so.3.17.0) is, without
loading it: ``$FEINT_MUJOCO_LIBRARY``, else inside the ``mujoco==3.17.0``
wheel (a dependency; the same file the feint CLI is pinned to), else None
(the extension's rpath then finds the ``.deps/mujoco-3.17.0`` of the
checkout that built it)."""

import importlib.util
import os
from typing import Optional

MUJOCO_LIBRARY = "libmujoco.so.3.17.0"


def library_path() -> Optional[str]:
    path = os.environ.get("FEINT_MUJOCO_LIBRARY")
    if path:
        if not os.path.exists(path):
            raise ImportError(f"FEINT_MUJOCO_LIBRARY={path} does not exist\n  fix: point it at a {MUJOCO_LIBRARY}")
        return path
    spec = importlib.util.find_spec("mujoco")  # finds the package without importing it
    for folder in (spec.submodule_search_locations or []) if spec else []:
        candidate = os.path.join(folder, MUJOCO_LIBRARY)
        if os.path.exists(candidate):
            return candidate
    return None
