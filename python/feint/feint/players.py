"""``feint.player(...)``: one feint player (``zoo:1``, ``zoo:PATH``, ``run:DIR``,
``transfer:DIR``, ``random``, ``zero``, ``mix:A,B``) in one seat of a game, as a
Python object: ``reset()`` before each episode, then ``act(obs)`` per step. It
is the agent ``feint match`` plays (a zoo LSTM's memory or a trained LSTM's
carried between steps inside it); samples come from its own RNG
(``seed``), so a stochastic player's actions are its own, not the match's
(which draws both seats from one RNG); deterministic actions are the match's.
"""

from typing import Optional

import numpy as np

from . import _checks, _native
from ._native import core


class Player:
    """See the module's documentation and ``feint.player``."""

    def __init__(
        self,
        spec: str,
        game: str,
        seat: int,
        seed: Optional[int] = None,
        physics: str = "faithful",
        assets: Optional[str] = None,
    ):
        if not _checks.whole(seat) or not 0 <= int(seat) < 2**32:
            raise ValueError(f"seat {seat!r} is not a seat number (0 or 1)")
        seed = _checks.seed(seed)
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> 1)
        self._core = core.Player(spec, game, int(seat), seed, physics, None if assets is None else str(assets))
        self.spec, self.game, self.seat = spec, game, int(seat)
        self.description = self._core.description
        self.obs_dim, self.act_dim = self._core.obs_dim, self._core.act_dim

    def reset(self, seed: Optional[int] = None) -> None:
        """Clears the episode's memory; with ``seed`` (0 to 2**64 - 1), reseeds the player's RNG."""
        self._core.reset(_checks.seed(seed))

    def act(self, obs, deterministic: bool = False) -> np.ndarray:
        """The action (float32, shape (act_dim,)) for one observation."""
        data = _native.to_f32_bytes(obs, (self.obs_dim,), f"the observation of seat {self.seat}")
        return _native.array(self._core.act(data, bool(deterministic)), "<f4", (self.act_dim,))

    def __repr__(self):
        return f"feint.player({self.spec!r}, {self.game!r}, seat={self.seat}): {self.description}"
