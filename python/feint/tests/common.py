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
