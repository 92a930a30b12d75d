"""Arguments checked before they reach Rust: a bad one is a ``ValueError``
naming the argument and its range (never an ``OverflowError`` from the
conversion, nor an abort)."""

from typing import Any, Optional

import numpy as np

#: A match seed is an unsigned 64-bit integer.
SEED_MAX = 2**64 - 1
#: More threads than this is a typo, not a machine.
THREADS_MAX = 4096


def whole(value: Any) -> bool:
    """Whether ``value`` is an integer (Python or numpy; not a bool)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def seed(value: Any, name: str = "seed") -> Optional[int]:
    """None, or a seed in [0, 2**64 - 1]."""
    if value is None:
        return None
    if not whole(value) or not 0 <= int(value) <= SEED_MAX:
        raise ValueError(f"{name} {value!r} is not a seed: give a whole number from 0 to 2**64 - 1, or None")
    return int(value)


def count(value: Any, name: str, low: int, high: int, what: str = "") -> int:
    """A whole number in [low, high]."""
    if not whole(value) or not low <= int(value) <= high:
        raise ValueError(f"{name} {value!r} must be a whole number from {low} to {high}{what}")
    return int(value)


def threads(value: Any) -> Optional[int]:
    """None (every core) or a number of threads in [1, THREADS_MAX]."""
    if value is None:
        return None
    return count(value, "threads", 1, THREADS_MAX, " (or None: one per core)")


def render_size(value: Any) -> tuple:
    """(width, height) in pixels, each from 1 to 8192."""
    try:
        width, height = value
    except (TypeError, ValueError):
        raise ValueError(f"render_size {value!r} must be (width, height) in pixels") from None
    return count(width, "render_size width", 1, 8192), count(height, "render_size height", 1, 8192)
