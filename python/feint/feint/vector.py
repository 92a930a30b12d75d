"""``feint.make_vec``: ``num_envs`` games as one Gymnasium ``VectorEnv``,
stepped together on Rust threads (the GIL released), observations, rewards and
flags handed back as numpy arrays with no per-game Python code.

Autoreset is Gymnasium 1.x's next-step mode: the step that ends game i's
episode returns its last observation; game i's next step starts its next
episode instead (its action ignored, reward 0, neither terminated nor
truncated). ``reset(seed=S)`` seeds game i with match seed S + i (Gymnasium's
convention for vector seeds), so game i plays the episodes of
``feint match --seed S+i``; a list gives each game its own seed.

``info`` follows Gymnasium's vector convention, each key an array over games
with a ``_key`` mask: ``reward_dense`` / ``reward_sparse`` / ``reward_env``
(shape (num_envs, 2), by seat) and ``opponent_reward`` on every step; at an
episode's end ``outcome`` (win0 / win1 / tie / error), ``won``,
``final_positions``, ``episode_length``, ``episode_returns``, ``error``.
"""

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _native
from .env import Games, learner_seat, spaces


def end_info(out, info, seat):
    """Adds the end-of-episode keys, masked to the games whose episode ended."""
    ended = out["outcome"] >= 0
    if not ended.any():
        return info
    outcome = np.array([_native.OUTCOMES.get(int(c), "") for c in out["outcome"]], dtype=object)
    errors = np.array([e if e is not None else "" for e in out["errors"]], dtype=object)
    for key, value in (
        ("outcome", outcome),
        ("won", out["outcome"] == seat),
        ("final_positions", out["final_positions"]),
        ("episode_length", out["length"].astype(np.int64)),
        ("episode_returns", out["returns"]),
    ):
        info[key], info["_" + key] = value, ended
    has_error = np.array([e is not None for e in out["errors"]])
    if has_error.any():
        info["error"], info["_error"] = errors, has_error
    return info


class FeintVecEnv(Games, gym.vector.VectorEnv):
    """See the module's documentation and ``feint.make_vec``."""

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        game,
        num_envs,
        opponent="zoo:1",
        seat=None,
        physics="faithful",
        reward="sparse",
        dense_weight=None,
        tie_reward=None,
        deterministic_opponent=False,
        mask_seat=None,
        threads=None,
        render_mode=None,
        render_size=(640, 480),
        assets=None,
        autoreset="next-step",
    ):
        self.seat = learner_seat(game, seat)
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs {num_envs!r} must be a whole number of at least 1")
        self._open(
            game,
            int(num_envs),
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
            autoreset=autoreset,
            threads=threads,
            assets=assets,
        )
        self.num_envs = int(num_envs)
        self.opponent_seat = 1 - self.seat
        self.single_observation_space, self.single_action_space = spaces(self.game_spec, self.seat)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._shape = (self.num_envs, *self.single_action_space.shape)
        self._what = f"the actions of seat {self.seat} ({self.game_spec['roles'][self.seat]})"
        self._started = False
        # The mask of the keys every step has, shared (read-only) by them all.
        self._every = np.ones(self.num_envs, bool)
        self._every.flags.writeable = False

    def reset(self, *, seed=None, options=None):
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"{len(seed)} seeds for {self.num_envs} games")
            seeds = [None if s is None else int(s) for s in seed]
        else:
            if seed is None and not self._started:
                seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> 1)
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        (obs,) = self._core.reset(seeds)
        self._started = True
        return _native.array(obs, "<f4", self.observation_space.shape), {}

    def step(self, actions):
        data = _native.to_f32_bytes(actions, self._shape, self._what)
        out = self._step([data])
        every = self._every
        info = {}
        for key in ("dense", "sparse", "env"):
            info["reward_" + key], info["_reward_" + key] = out[key], every
        info["opponent_reward"], info["_opponent_reward"] = out["opponent_reward"], every
        info = end_info(out, info, self.seat)
        return out["obs"][0], out["reward"][:, 0], out["terminated"], out["truncated"], info

    def _step(self, data):
        return _native.step_arrays(self._core.step(data), self.num_envs, [self.seat], self.game_spec["obs_dim"])

    def render(self):
        """Frames of every game (a tuple of arrays, as Gymnasium's vector envs give them)."""
        if self.render_mode is None:
            return self._frame(0)  # None, with the warning
        return tuple(self._frame(i) for i in range(self.num_envs))

    def timing(self):
        """Where ``step``'s time went since the games were made: ``steps`` (env
        steps, one per game per call), ``step_seconds`` (wall time of its Rust
        part), ``game_seconds`` (thread time in the games' own steps, physics
        and rules, summed over the games) and ``threads``. The physics-only
        rate of the same steps is ``steps / (game_seconds / threads)``."""
        return self._core.timing()

    def close_extras(self, **kwargs):
        self._core.close()
