"""``feint.player(...)``: one feint player (``zoo:1``, ``zoo:PATH``, ``run:DIR``,
``transfer:DIR``, ``random``, ``zero``, ``mix:A,B``) in one seat of a game, as a
Python object: ``reset()`` before each episode, then ``act(obs)`` per step. It
is the agent ``feint match`` plays (a zoo LSTM's memory or a trained LSTM's
carried between steps inside it). Its samples come from its own RNG
(``seed``), or with ``act(obs, draw_from=env)`` from the RNG of the episode
that env plays, which is how ``feint match`` draws both seats: a stochastic
player acting that way plays the match's games (deterministic actions are the
match's either way).
"""

from typing import Any, Optional

import numpy as np

from . import _checks, _native
from ._native import core


def _episode_of(draw_from):
    """The (core, game index) of a ``draw_from`` argument."""
    env, index = draw_from if isinstance(draw_from, tuple) else (draw_from, 0)
    env = getattr(env, "unwrapped", env)  # through Gymnasium's and PettingZoo's wrappers
    core_envs = getattr(env, "_core", None)
    if not isinstance(core_envs, core.Envs) or not _checks.whole(index):
        raise ValueError(
            f"draw_from {draw_from!r}: give a feint env (feint.make, gymnasium.make('feint/...'), "
            "feint.parallel_env) or (feint.make_vec env, game index)"
        )
    if not 0 <= int(index) < getattr(env, "num_envs", 1):
        raise ValueError(f"draw_from: game {index} is not one of the env's {getattr(env, 'num_envs', 1)} games")
    return core_envs, int(index)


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

    def act(self, obs, deterministic: bool = False, draw_from: Any = None) -> np.ndarray:
        """The action (float32, shape (act_dim,)) for one observation: the mean
        action with ``deterministic``, else a sample from the player's own RNG
        or, with ``draw_from``, from the RNG of the episode that env plays
        (``feint.make`` / ``gymnasium.make`` env, ``feint.parallel_env``, or
        ``(feint.make_vec env, game index)``): the stream ``feint match`` draws
        both seats' samples from, so the episode is the match's, stochastic
        players included (with the parallel env, act for seat 0 first)."""
        data = _native.to_f32_bytes(obs, (self.obs_dim,), f"the observation of seat {self.seat}")
        source = None if draw_from is None else _episode_of(draw_from)
        return _native.array(self._core.act(data, bool(deterministic), source), "<f4", (self.act_dim,))

    def __repr__(self):
        return f"feint.player({self.spec!r}, {self.game!r}, seat={self.seat}): {self.description}"
