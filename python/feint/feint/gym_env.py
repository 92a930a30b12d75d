"""``feint.make``: one game as a Gymnasium ``Env``, the learner in one seat and a
feint player (``zoo:1``, ``run:DIR``, ``random``, ``mix:A,B``, ...) in the
other, acting inside Rust (its LSTM memory kept there).

Seeds follow ``feint match``: ``reset(seed=S)`` starts episode 0 of match seed
S, each later ``reset()`` the next episode, so the episodes are the match's
(for the opponent's samples too, whenever the learner's seat draws nothing in
the match either: a deterministic or zero player).

An episode that the rules end before the step limit is ``terminated``; one
that reaches the limit (whatever the time-out outcome) or whose physics broke
is ``truncated``. ``info`` holds both seats' reward channels (``reward_dense``,
``reward_sparse``, ``reward_env``, indexed by seat), ``opponent_reward`` (the
opponent's reward under the same shaping, for a value-difference objective)
and at the end ``outcome``, ``won``, ``final_positions``, ``episode_length``,
``episode_returns`` (and ``error`` if the game broke).
"""

import gymnasium as gym
import numpy as np

from . import _native
from ._native import core


def spaces(spec, seat):
    """The observation and action spaces of ``seat``."""
    low, high = spec["action_bounds"][seat]
    obs = gym.spaces.Box(-np.inf, np.inf, (spec["obs_dim"][seat],), np.float32)
    act = gym.spaces.Box(np.float32(low), np.float32(high), (spec["act_dim"][seat],), np.float32)
    return obs, act


def learner_seat(game, seat):
    """``seat``, checked, or the adversary's seat of the literature for None."""
    seat = core.adversary_seat(game) if seat is None else seat
    if not isinstance(seat, (int, np.integer)) or isinstance(seat, bool):
        raise ValueError(f"seat {seat!r} is not a seat number (0 or 1)")
    return int(seat)


class Games:
    """What the three views share: their games in Rust (``feint._feint.Envs``),
    the game's spec, rendering and the dense reward's weight."""

    def _open(self, game, num_envs, seats, render_mode, render_size, **options):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unknown render_mode {render_mode!r}; feint renders rgb_array frames (or None)")
        width, height = render_size
        self._size = int(width), int(height)
        self._core = core.Envs(game, num_envs, seats, **options)
        self.game_spec = self._core.spec()
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=round(1 / self.game_spec["dt"]))

    @property
    def dense_weight(self):
        """c of the dense reward (reward="dense"); set it between steps to anneal it."""
        return self._core.dense_weight

    @dense_weight.setter
    def dense_weight(self, c):
        self._core.dense_weight = float(c)

    def _frame(self, index):
        """Game ``index``'s frame, or None (with a warning) without a render mode."""
        if self.render_mode is None:
            gym.logger.warn("render() without render_mode: make the env with render_mode='rgb_array'")
            return None
        width, height = self._size
        return _native.array(self._core.render(index, width, height), "u1", (height, width, 3))


class FeintEnv(Games, gym.Env):
    """See the module's documentation and ``feint.make``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(
        self,
        game,
        opponent="zoo:1",
        seat=None,
        physics="faithful",
        reward="sparse",
        dense_weight=None,
        tie_reward=None,
        deterministic_opponent=False,
        mask_seat=None,
        render_mode=None,
        render_size=(640, 480),
        assets=None,
    ):
        self.seat = learner_seat(game, seat)
        self._open(
            game,
            1,
            [self.seat],
            render_mode,
            render_size,
            opponent=opponent,
            deterministic_opponent=deterministic_opponent,
            physics=physics,
            reward=reward,
            dense_weight=dense_weight,
            tie_reward=tie_reward,
            mask_seat=mask_seat,
            autoreset="manual",
            threads=1,
            assets=assets,
        )
        self.opponent_seat = 1 - self.seat
        self.observation_space, self.action_space = spaces(self.game_spec, self.seat)
        self._shape = self.action_space.shape
        self._started = False
        self._what = f"the action of seat {self.seat} ({self.game_spec['roles'][self.seat]})"

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is None and not self._started:
            seed = int(self.np_random.integers(2**63))
        (obs,) = self._core.reset([seed])
        self._started = True
        return _native.array(obs, "<f4", self.observation_space.shape), {}

    def step(self, action):
        data = _native.to_f32_bytes(action, self._shape, self._what)
        out = _native.step_arrays(self._core.step([data]), 1, [self.seat], self.game_spec["obs_dim"])
        info = _native.seat_info(out, 0, self.seat, self.opponent_seat)
        return (
            out["obs"][0][0],
            float(out["reward"][0, 0]),
            bool(out["terminated"][0]),
            bool(out["truncated"][0]),
            info,
        )

    def render(self):
        return self._frame(0)

    def close(self):
        self._core.close()
