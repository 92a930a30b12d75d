#!/usr/bin/env bash
# Developer entry point. Every subcommand sets up what it needs first.
#   ./x demo          run the main job (the shipped adversary beating the zoo runner, with a GIF; then a short attack of your own)
#   ./x test          run the whole test suite
#   ./x setup         install the pinned MuJoCo library into .deps/, and EGL for rendering (idempotent)
#   ./x setup-python  make .deps/venv with feint's Python packages (python/*: feint, the Ray driver, ...)
#   ./x feint ARGS    run the feint CLI (release build) with ARGS
#   ./x bench ARGS    measure throughput (feint bench ARGS)
set -euo pipefail
cd "$(dirname "$0")"

MUJOCO_VERSION=3.17.0
MUJOCO_DIR=.deps/mujoco-$MUJOCO_VERSION
# Tests and CI read the upstream data from the shared folder beside the
# checkout when there is one; elsewhere feint uses (and fills) its cache.
if [ -z "${FEINT_ASSETS:-}" ] && [ -d ../shared/upstream/multiagent-competition ]; then
  export FEINT_ASSETS="$(cd ../shared/upstream/multiagent-competition && pwd)"
fi

setup() {
  if [ -f "$MUJOCO_DIR/libmujoco.so" ]; then return; fi
  command -v cargo >/dev/null || { echo "error: cargo not found; install Rust from https://rustup.rs" >&2; exit 1; }
  echo "installing MuJoCo $MUJOCO_VERSION into $MUJOCO_DIR (from the PyPI wheel)" >&2
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' RETURN
  python3 -m pip download -q --no-deps --only-binary=:all: \
    --python-version 3.11 --implementation cp --abi cp311 \
    --platform manylinux_2_28_x86_64 -d "$tmp" "mujoco==$MUJOCO_VERSION"
  mkdir -p "$MUJOCO_DIR.partial"
  python3 - "$tmp"/mujoco-*.whl "$MUJOCO_DIR.partial" <<'PY'
import sys, zipfile
whl, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(whl) as z:
    names = [n for n in z.namelist() if n.startswith("mujoco/libmujoco.so")]
    if not names:
        sys.exit(f"error: {whl} holds no libmujoco.so")
    for n in names:
        with open(f"{out}/{n.split('/')[-1]}", "wb") as f:
            f.write(z.read(n))
PY
  ln -sf "libmujoco.so.$MUJOCO_VERSION" "$MUJOCO_DIR.partial/libmujoco.so"
  rm -rf "$MUJOCO_DIR" && mv "$MUJOCO_DIR.partial" "$MUJOCO_DIR"
}

# The Python side (python/*: the Ray driver, the PettingZoo adapter, and
# feint's own Python package, which brings the `mujoco` bindings of the
# pinned version that the games' independent check against gym_compete
# uses: crates/feint-games/tests/gym_compete_check.py) in its own virtual
# environment, remade when a package's pyproject.toml changes. The `feint` package is a compiled
# extension (crates/feint-py, built by maturin into target/ like the rest),
# reinstalled every time so it follows the Rust code; cargo rebuilds only
# what changed.
VENV=.deps/venv
setup_python() {
  local stamp pure
  stamp=$(cat python/*/pyproject.toml | sha256sum | cut -d' ' -f1)
  if [ "$(cat "$VENV/.feint-stamp" 2>/dev/null)" != "$stamp" ]; then
    echo "installing feint's Python packages into $VENV" >&2
    rm -rf "$VENV"
    python3 -m venv "$VENV"
    pure=$(for p in python/*/; do [ "$p" = python/feint/ ] || printf -- '-e %s ' "$p"; done)
    "$VENV/bin/pip" install -q --disable-pip-version-check maturin==1.16.0 $pure
    echo "$stamp" > "$VENV/.feint-stamp"
  fi
  PATH="$PWD/$VENV/bin:$PATH" "$VENV/bin/pip" install -q --disable-pip-version-check --no-build-isolation -e 'python/feint[video]'
}

# Rendering (feint match --video, the demo's GIF) loads libEGL at run time and
# draws with Mesa's software OpenGL; nothing else needs it. Installed here when
# missing and apt-get can (as root); otherwise videos are refused with the fix
# and their tests skip with a message.
EGL_PACKAGES="libegl1 libegl-mesa0 libgl1-mesa-dri"
have_egl() { ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1 ' && ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa.so.0 '; }
setup_egl() {
  if have_egl; then return; fi
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing EGL and Mesa's software OpenGL for rendering: $EGL_PACKAGES" >&2
    apt-get update -qq >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $EGL_PACKAGES >&2 \
      || echo "warning: could not install $EGL_PACKAGES; videos will not render" >&2
  else
    echo "note: no EGL / Mesa here; to render videos: sudo apt-get install $EGL_PACKAGES" >&2
  fi
}

# The tests also film MP4 through ffmpeg (optional for users: feint names the
# package when a video needs it); installed for them when missing and apt-get can.
setup_ffmpeg() {
  if command -v ffmpeg >/dev/null; then return; fi
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing ffmpeg for the MP4 tests" >&2
    apt-get update -qq >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends ffmpeg >&2 \
      || echo "warning: could not install ffmpeg; the MP4 test will skip" >&2
  fi
}

# The durability test watches feint's system calls with strace; installed
# for it when missing and apt-get can.
setup_strace() {
  if command -v strace >/dev/null; then return; fi
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing strace for the durability test" >&2
    apt-get update -qq >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends strace >&2 \
      || echo "warning: could not install strace; the durability test will skip (and fail under CI)" >&2
  fi
}

# PettingZoo's render_test of render_mode="human" (a Tk window) runs under a
# virtual X display in the Python tests; installed for them when missing and apt-get can.
setup_xvfb() {
  if command -v Xvfb >/dev/null; then return; fi
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing Xvfb for the human-rendering test" >&2
    apt-get update -qq >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends xvfb >&2 \
      || echo "warning: could not install xvfb; the human-rendering tests will skip (and fail under CI)" >&2
  fi
}

# Commands that feint prints for you to paste start with this.
export FEINT_COMMAND="./x feint"

# The first build (a few minutes) shows cargo's progress; later ones are quiet.
build() {
  if [ -x "${CARGO_TARGET_DIR:-target}/release/feint" ]; then
    cargo build --release -q -p feint
  else
    echo "building feint (release; the first build takes a few minutes)" >&2
    cargo build --release -p feint
  fi
}

# The help is the comment at the top of this file.
usage() { awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; }

cmd=${1:-help}; shift || true
case "$cmd" in
  setup) setup; setup_egl ;;
  setup-python) setup; setup_python ;;
  test)  setup; setup_egl; setup_ffmpeg; setup_strace; setup_xvfb; setup_python
         # Where EGL and ffmpeg are installed the rendering tests must use them, not skip.
         if have_egl; then export FEINT_REQUIRE_RENDER=1; fi
         if command -v ffmpeg >/dev/null; then export FEINT_REQUIRE_FFMPEG=1; fi
         cargo test --release --workspace "$@"
         # The Python packages' tests drive the feint binary the Rust tests built.
         for t in python/*/tests; do
           FEINT_BIN="$PWD/${CARGO_TARGET_DIR:-target}/release/feint" "$VENV/bin/python" -m unittest discover -s "$t" -v
         done
         # The dependency list of the architecture map, against the Cargo.toml files.
         docs/check-architecture.sh
         # Every command of the walk-through, as written.
         docs/check-guide.sh ;;
  demo)  setup; setup_egl; build; cargo run --release -q -p feint -- demo "$@" ;;
  feint) setup; build; cargo run --release -q -p feint -- "$@" ;;
  bench) setup; build; cargo run --release -q -p feint -- bench "$@" ;;
  help|-h|--help) usage ;;
  *) echo "unknown command: $cmd" >&2; usage >&2; exit 1 ;;
esac
