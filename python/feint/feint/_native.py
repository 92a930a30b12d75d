"""Loads the compiled half of feint (``feint._feint``) and the MuJoCo library it
links against, and converts arrays to and from it.

libmujoco.so.3.17.0 is found, in this order, at ``$FEINT_MUJOCO_LIBRARY``, inside
the ``mujoco==3.17.0`` wheel (a dependency; the same file the feint CLI is
pinned to), or through the extension's rpath (the ``.deps/mujoco-3.17.0`` folder
of the checkout that built it). It is loaded by its soname before the extension,
so the extension binds to that copy.
"""

import ctypes
import importlib.util
import sys

import numpy as np

from ._mujoco import MUJOCO_LIBRARY, library_path

_path = library_path()
if _path is not None:
    ctypes.CDLL(_path, mode=ctypes.RTLD_GLOBAL)
try:
    from . import _feint as core  # noqa: E402
except ImportError as e:
    if MUJOCO_LIBRARY not in str(e):
        raise
    raise ImportError(
        f"feint could not load MuJoCo ({e})\n  fix: pip install mujoco==3.17.0, or set FEINT_MUJOCO_LIBRARY "
        f"to a {MUJOCO_LIBRARY}"
    ) from None


_drawn = False


def before_first_frame():
    """Imports triton (PyPI's torch brings it) before the renderer loads Mesa,
    once per process: triton's own LLVM crashes the process when it is first
    loaded after Mesa's, as SB3's PPO does when it builds its optimizer."""
    global _drawn
    if _drawn:
        return
    _drawn = True
    if "triton" not in sys.modules and importlib.util.find_spec("triton") is not None:
        import triton  # noqa: F401


def to_f32_bytes(values, shape, what):
    """float32 bytes of ``values``, which must have ``shape`` and a real number dtype."""
    arr = np.asarray(values)
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"{what}: dtype {arr.dtype} is not a real number type; give float32 values")
    if arr.shape != tuple(shape):
        raise ValueError(f"{what}: shape {arr.shape}, expected {tuple(shape)}")
    with np.errstate(over="ignore"):  # a value beyond float32 becomes inf, which feint refuses by name
        return np.ascontiguousarray(arr, dtype="<f4").tobytes()


def array(buffer, dtype, shape):
    """A numpy view of a buffer the extension returned (writable, not copied)."""
    return np.frombuffer(buffer, dtype=dtype).reshape(shape)


OUTCOMES = {0: "win0", 1: "win1", 2: "tie", 3: "error"}


def seat_info(out, game, seat, opponent_seat):
    """The info dict of game ``game`` for ``seat``: both seats' reward channels
    (indexed by seat), the opponent's shaped reward, and at an episode's end its
    outcome (win0 / win1 / tie / error, as ``feint match`` writes it), whether
    ``seat`` won, the final root positions, the length and the env returns."""
    info = {
        "reward_dense": out["dense"][game].copy(),
        "reward_sparse": out["sparse"][game].copy(),
        "reward_env": out["env"][game].copy(),
    }
    if opponent_seat is not None:
        info["opponent_reward"] = float(out["opponent_reward"][game])
    code = int(out["outcome"][game])
    if code >= 0:
        info["outcome"] = OUTCOMES[code]
        info["won"] = code == seat
        info["final_positions"] = out["final_positions"][game].copy()
        info["episode_length"] = int(out["length"][game])
        info["episode_returns"] = out["returns"][game].copy()
        if out["errors"][game] is not None:
            info["error"] = out["errors"][game]
    return info


def step_arrays(out, num_envs, seats, obs_dims):
    """The extension's step result with numpy arrays in place of its buffers."""
    n = num_envs
    result = dict(out)
    result["obs"] = [array(b, "<f4", (n, obs_dims[s])) for b, s in zip(out["obs"], seats)]
    if "final_obs" in out:
        result["final_obs"] = [array(b, "<f4", (n, obs_dims[s])) for b, s in zip(out["final_obs"], seats)]
    result["reward"] = array(out["reward"], "<f8", (n, len(seats)))
    for key in ("dense", "sparse", "env", "returns"):
        result[key] = array(out[key], "<f8", (n, 2))
    if "opponent_reward" in out:
        result["opponent_reward"] = array(out["opponent_reward"], "<f8", (n,))
    for key in ("terminated", "truncated"):
        result[key] = array(out[key], "u1", (n,)).view(bool)  # the extension writes 0 or 1
    result["outcome"] = array(out["outcome"], "i1", (n,))
    result["length"] = array(out["length"], "<u8", (n,))
    result["final_positions"] = array(out["final_positions"], "<f8", (n, 2, 3))
    return result
