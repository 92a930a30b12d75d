"""``feint.make_vec``: ``num_envs`` games as one Gymnasium ``VectorEnv``,
stepped together on Rust threads (the GIL released), observations, rewards and
flags handed back as numpy arrays with no per-game Python code.

Autoreset is Gymnasium 1.x's next-step mode: the step that ends game i's
episode returns its last observation; game i's next step starts its next
episode instead (its action ignored, reward 0, neither terminated nor
truncated). With ``autoreset=AutoresetMode.SAME_STEP`` the step that ends an
episode returns the next one's first observation, the last one in
``info["final_obs"]`` and the end keys in ``info["final_info"]``
(``metadata["autoreset_mode"]`` says which). ``reset(seed=S)`` seeds game i with match seed S + i (Gymnasium's
convention for vector seeds), so game i plays the episodes of
``feint match --seed S+i``; a list gives each game its own seed.

``info`` follows Gymnasium's vector convention, each key an array over games
with a ``_key`` mask: ``reward_dense`` / ``reward_sparse`` / ``reward_env``
(shape (num_envs, 2), by seat) and ``opponent_reward`` on every step; at an
episode's end ``outcome`` (win0 / win1 / tie / error), ``won``,
``final_positions``, ``episode_length``, ``episode_returns``, ``error``.
"""

from typing import Any, Dict, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _checks, _native
from .gym_env import RENDER_FPS, Games, learner_seat, spaces

#: The autoreset modes feint's games run (Gymnasium's name: feint's).
AUTORESET = {AutoresetMode.NEXT_STEP: "next-step", AutoresetMode.SAME_STEP: "same-step"}
#: More games than this do not fit in any memory (the Rust side checks the real bound).
NUM_ENVS_MAX = 2**32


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

    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        game: str,
        num_envs: int,
        opponent: str = "zoo:1",
        seat: Optional[int] = None,
        physics: str = "faithful",
        reward: str = "sparse",
        *,
        dense_weight: Optional[float] = None,
        tie_reward: Optional[float] = None,
        deterministic_opponent: bool = False,
        mask_seat: Optional[int] = None,
        threads: Optional[int] = None,
        render_mode: Optional[str] = None,
        render_size: Tuple[int, int] = (640, 480),
        assets: Optional[str] = None,
        autoreset: Union[AutoresetMode, str] = AutoresetMode.NEXT_STEP,
    ):
        self.seat = learner_seat(game, seat)
        num_envs = _checks.count(num_envs, "num_envs", 1, NUM_ENVS_MAX, " (games that fit in memory)")
        modes = {**AUTORESET, **{v: k for k, v in AUTORESET.items()}}
        if autoreset not in modes:
            raise ValueError(f"autoreset {autoreset!r}: feint's vector env runs {' or '.join(AUTORESET.values())}")
        mode = autoreset if isinstance(autoreset, AutoresetMode) else modes[autoreset]
        self._physics, self._reward, self._opponent, self._threads = physics, reward, opponent, threads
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
            autoreset=AUTORESET[mode],
            threads=threads,
            assets=assets,
        )
        self.metadata["autoreset_mode"] = mode  # the mode the games run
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

    def reset(
        self, *, seed: Optional[Union[int, Sequence[Optional[int]]]] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts an episode in every game: game i plays episode 0 of match seed
        ``seed + i`` (``seed`` from 0 to 2**64 - num_envs), or of ``seed[i]`` for
        a list of seeds (each 0 to 2**64 - 1, or None: that game's next episode)."""
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: {len(seed)} seeds for {self.num_envs} games")
            seeds = [_checks.seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        else:
            seed = _checks.seed(seed)
            if seed is not None and seed > _checks.SEED_MAX - (self.num_envs - 1):
                raise ValueError(
                    f"seed {seed}: game i plays seed + i, so with {self.num_envs} games seed must be from 0 to "
                    f"2**64 - {self.num_envs}"
                )
            if seed is None and not self._started:
                seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> 1)
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        (obs,) = self._core.reset(seeds)
        self._started = True
        return _native.array(obs, "<f4", self.observation_space.shape), {}

    def step(self, actions) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """One step of every game with ``actions`` (shape (num_envs, act_dim))."""
        data = _native.to_f32_bytes(actions, self._shape, self._what)
        out = self._step([data])
        every = self._every
        info = {}
        for key in ("dense", "sparse", "env"):
            info["reward_" + key], info["_reward_" + key] = out[key], every
        info["opponent_reward"], info["_opponent_reward"] = out["opponent_reward"], every
        if "final_obs" not in out:
            info = end_info(out, info, self.seat)
        else:
            # Same-step autoreset (Gymnasium's convention): the ended episodes' last
            # observations and end keys under final_obs / final_info, masked to them.
            ended = out["terminated"] | out["truncated"]
            if ended.any():
                info["final_obs"], info["_final_obs"] = out["final_obs"][0], ended
                info["final_info"], info["_final_info"] = end_info(out, {}, self.seat), ended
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
        if self._core is not None:
            self._core.close()

    def __repr__(self) -> str:
        role = self.game_spec["roles"][self.seat]
        threads = self.timing()["threads"] if not self._core.closed else self._threads
        return (
            f"FeintVecEnv({self._describe()}, num_envs={self.num_envs}, seat={self.seat} ({role}), "
            f"opponent={self._opponent!r}, threads={threads}, autoreset_mode={self.metadata['autoreset_mode'].value}"
            f"{', closed' if self._core.closed else ''})"
        )
