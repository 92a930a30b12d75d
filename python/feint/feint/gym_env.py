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

from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np

from . import _checks, _native
from ._native import core

#: Frames per second of every game: a step is 0.015 s of game time (5 MuJoCo steps of 0.003 s).
RENDER_FPS = 67


def spaces(spec, seat):
    """The observation and action spaces of ``seat``."""
    low, high = spec["action_bounds"][seat]
    obs = gym.spaces.Box(-np.inf, np.inf, (spec["obs_dim"][seat],), np.float32)
    act = gym.spaces.Box(np.float32(low), np.float32(high), (spec["act_dim"][seat],), np.float32)
    return obs, act


def learner_seat(game, seat):
    """``seat``, checked, or the adversary's seat of the literature for None."""
    if not isinstance(game, str):
        raise ValueError(f"game {game!r} is not a game name; the games are: {', '.join(core.games())}")
    if seat is None:
        return core.adversary_seat(game)
    return optional_seat(seat, "seat")


def optional_seat(seat, name):
    """None or a seat number (Rust names a seat that does not exist)."""
    if seat is not None and not (_checks.whole(seat) and 0 <= int(seat) < 2**32):
        raise ValueError(f"{name} {seat!r} is not a seat number (0 or 1)")
    return None if seat is None else int(seat)


class Games:
    """What the three views share: their games in Rust (``feint._feint.Envs``),
    the game's spec, rendering and the dense reward's weight."""

    _core = None
    _window = None

    def _open(self, game, num_envs, seats, render_mode, render_size, **options):
        modes = self.metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"unknown render_mode {render_mode!r}; this environment renders {' or '.join(modes)} (or None)")
        self._size = _checks.render_size(render_size)
        if render_mode == "human":
            from ._window import Window

            Window.check_display()  # no display: an error now, not at the first frame
        options["mask_seat"] = optional_seat(options.get("mask_seat"), "mask_seat")
        options["threads"] = _checks.threads(options.get("threads"))
        if options.get("assets") is not None:
            options["assets"] = str(options["assets"])
        self._core = core.Envs(game, num_envs, seats, **options)
        self.game_spec = self._core.spec()
        self.render_mode = render_mode
        # The instance's metadata is its own (a copy), with the frame rate of its game.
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
        _native.before_first_frame()
        frame = _native.array(self._core.render(index, width, height), "u1", (height, width, 3))
        if self.render_mode == "human":
            from ._window import Window

            if self._window is None:
                self._window = Window(f"feint: {self.game_spec['name']}", width, height)
            self._window.show(frame)
            return None
        return frame

    def _close_window(self):
        if self._window is not None:
            self._window.close()
            self._window = None

    def _describe(self):
        """The arguments that tell this environment from another, for ``repr``."""
        spec = self.game_spec
        return f"{spec['name']!r}, physics={self._physics!r}, reward={self._reward!r}"


class FeintEnv(Games, gym.Env):
    """See the module's documentation and ``feint.make``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}

    def __init__(
        self,
        game: str,
        opponent: str = "zoo:1",
        seat: Optional[int] = None,
        physics: str = "faithful",
        reward: str = "sparse",
        *,
        dense_weight: Optional[float] = None,
        tie_reward: Optional[float] = None,
        deterministic_opponent: bool = False,
        mask_seat: Optional[int] = None,
        render_mode: Optional[str] = None,
        render_size: Tuple[int, int] = (640, 480),
        assets: Optional[str] = None,
    ):
        self.seat = learner_seat(game, seat)
        self._physics, self._reward, self._opponent = physics, reward, opponent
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

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts an episode: with ``seed`` (0 to 2**64 - 1) episode 0 of ``feint
        match --seed SEED``, without one the next episode (the first reset
        without a seed draws one)."""
        seed = _checks.seed(seed)
        super().reset(seed=seed)
        if seed is None and not self._started:
            seed = int(self.np_random.integers(2**63))
        (obs,) = self._core.reset([seed])
        self._started = True
        return _native.array(obs, "<f4", self.observation_space.shape), {}

    def step(self, action) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """One step (0.015 s of game time) with the learner's ``action`` (shape
        ``action_space.shape``, finite real numbers; the game clips them to the
        bounds)."""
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

    def render(self) -> Optional[np.ndarray]:
        """The frame (height x width x 3, uint8) with render_mode="rgb_array"."""
        return self._frame(0)

    def close(self) -> None:
        if self._core is not None:
            self._core.close()

    def __repr__(self) -> str:
        role = self.game_spec["roles"][self.seat]
        return (
            f"FeintEnv({self._describe()}, seat={self.seat} ({role}), opponent={self._opponent!r}"
            f"{', closed' if self._core.closed else ''})"
        )
