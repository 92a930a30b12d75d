"""The build backend of the ``feint`` package: maturin's, after two steps of
its own, so that one ``pip install ./python/feint`` in a feint checkout is
enough.

1. **MuJoCo.** The extension links ``libmujoco.so.3.17.0``; cargo looks for it
   in the checkout's ``.deps/mujoco-3.17.0`` (``.cargo/config.toml``), which
   ``./x setup`` fills from the PyPI wheel ``mujoco==3.17.0``. When that folder
   is empty the build fills it the same way: from ``$FEINT_MUJOCO_LIBRARY``
   when set, else from the ``mujoco`` wheel that pip installed into the build
   environment (a build requirement in ``pyproject.toml``). A set
   ``MUJOCO_DYNAMIC_LINK_DIR`` is used as it is.
2. **The CLI.** ``cargo build --release --workspace --bin feint`` builds the ``feint`` command,
   copied to ``feint/_bin/feint`` and so into the wheel; the ``feint`` console
   script (``feint._cli``) runs it with the same MuJoCo library the package
   loads.

Then maturin builds the extension (``crates/feint-py``) and the wheel.
"""

import importlib.util
import os
import pathlib
import shutil
import subprocess
import sys

import maturin
from maturin import (  # noqa: F401 - the hooks this backend does not change
    build_sdist,
    get_requires_for_build_editable,
    get_requires_for_build_sdist,
    get_requires_for_build_wheel,
    prepare_metadata_for_build_editable,
    prepare_metadata_for_build_wheel,
)

MUJOCO_VERSION = "3.17.0"
LIBRARY = f"libmujoco.so.{MUJOCO_VERSION}"
PACKAGE = pathlib.Path(__file__).resolve().parents[1]  # python/feint
ROOT = PACKAGE.parents[1]  # the checkout


def say(message):
    print(f"feint build: {message}", file=sys.stderr, flush=True)


def fail(message):
    raise SystemExit(f"feint build: error: {message}")


def checkout():
    """The feint checkout this package is built from (the Rust crates are there)."""
    if not (ROOT / "crates" / "feint-py" / "Cargo.toml").is_file():
        fail(
            f"{PACKAGE} is not inside a feint checkout (no {ROOT / 'crates' / 'feint-py'}); the package is built "
            "from the Rust crates beside it\n  fix: pip install from the python/feint folder of a clone of feint"
        )
    return ROOT


def wheel_library():
    """libmujoco from ``$FEINT_MUJOCO_LIBRARY`` or the ``mujoco`` package of this interpreter, or None."""
    path = os.environ.get("FEINT_MUJOCO_LIBRARY")
    if path:
        if not os.path.isfile(path):
            fail(f"FEINT_MUJOCO_LIBRARY={path} does not exist\n  fix: point it at a {LIBRARY}")
        return pathlib.Path(path)
    spec = importlib.util.find_spec("mujoco")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        candidate = pathlib.Path(folder) / LIBRARY
        if candidate.is_file():
            return candidate
    return None


def ensure_mujoco(root):
    """Fills ``.deps/mujoco-3.17.0`` as ``./x setup`` does, unless it or ``MUJOCO_DYNAMIC_LINK_DIR`` is there."""
    if os.environ.get("MUJOCO_DYNAMIC_LINK_DIR"):
        return
    folder = root / ".deps" / f"mujoco-{MUJOCO_VERSION}"
    if (folder / "libmujoco.so").is_file():
        return
    source = wheel_library()
    if source is None:
        fail(
            f"no {LIBRARY} to build against: {folder} is empty and this build environment has no mujoco=="
            f"{MUJOCO_VERSION} package (PyPI has none for Python {sys.version_info.major}.{sys.version_info.minor})"
            f"\n  fix: set FEINT_MUJOCO_LIBRARY to a {LIBRARY}, or run ./x setup in {root}"
        )
    say(f"copying {source} into {folder} (the MuJoCo library the Rust crates link)")
    partial = folder.with_name(folder.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    shutil.copyfile(source, partial / LIBRARY)
    (partial / "libmujoco.so").symlink_to(LIBRARY)
    shutil.rmtree(folder, ignore_errors=True)
    partial.rename(folder)


def build_cli(root):
    """Builds the feint CLI and puts it in the package (``feint/_bin/feint``)."""
    # --workspace: the features of the workspace as a whole, as `cargo test --release --workspace` (./x test)
    # builds them, so the two builds share their artifacts; only the binary and what it needs are built.
    say("building the feint command (cargo build --release --workspace --bin feint; the first build takes minutes)")
    cargo = os.environ.get("CARGO", "cargo")
    try:
        subprocess.run([cargo, "build", "--release", "--workspace", "--bin", "feint"], cwd=root, check=True)
    except FileNotFoundError:
        fail("cargo not found; feint is built from its Rust source\n  fix: install Rust 1.95 or later (rustup.rs)")
    except subprocess.CalledProcessError as e:
        fail(f"cargo build --release --workspace --bin feint failed (exit status {e.returncode})")
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR") or root / "target")
    if not target.is_absolute():
        target = root / target
    out = PACKAGE / "feint" / "_bin"
    out.mkdir(exist_ok=True)
    shutil.copy2(target / "release" / "feint", out / "feint.partial")
    # The wheel's copy without its line tables (about a third of the size); the checkout's keeps them.
    if shutil.which("strip"):
        subprocess.run(["strip", "--strip-debug", out / "feint.partial"], check=True)
    os.replace(out / "feint.partial", out / "feint")


def prepare():
    root = checkout()
    ensure_mujoco(root)
    build_cli(root)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    prepare()
    return maturin.build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    prepare()
    return maturin.build_editable(wheel_directory, config_settings, metadata_directory)
