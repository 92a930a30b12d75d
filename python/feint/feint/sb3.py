"""A Stable-Baselines3 ``VecEnv`` over feint's Rust-vectorized games:

    import feint
    from stable_baselines3 import PPO
    model = PPO("MlpPolicy", feint.sb3.make_vec("you-shall-not-pass", 16, opponent="zoo:1"))

(``feint.sb3`` imports SB3, and so torch, when first used; ``import feint``
does not.) ``feint.make_vec`` gives a Gymnasium ``VectorEnv``, whose API SB3
does not take; ``feint.sb3.make_vec`` takes the same arguments, and
``feint.sb3.wrap(envs)`` turns a ``feint.make_vec`` env into this one.

The games restart in the step that ends an episode, as SB3 expects: the
observation returned is the next episode's first one, the last one is in
``infos[i]["terminal_observation"]`` and a time-limit end sets
``infos[i]["TimeLimit.truncated"]``. Each info also holds ``make_vec``'s keys for
that game (``reward_dense``, ``opponent_reward``, ``outcome``, ``won``, ...).
Wrap it in ``VecMonitor`` for episode statistics.

``get_attr`` / ``env_method`` see one game per index (``FeintGame``: its
``render()``, ``seat``, ``game_spec``, spaces, ``dense_weight``, ...);
``set_attr`` sets ``dense_weight`` (shared by all games: ``indices`` must name
them all) and nothing else.
"""

from typing import Any, List, Optional, Sequence, Union

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from . import _native
from .vector import FeintVecEnv

Indices = Union[None, int, Sequence[int]]


class FeintGame:
    """Game ``index`` of a ``FeintSB3VecEnv``, as ``get_attr`` and ``env_method`` see it."""

    def __init__(self, envs: FeintVecEnv, index: int):
        self._envs, self.index = envs, index
        self.observation_space = envs.single_observation_space
        self.action_space = envs.single_action_space
        self.seat, self.game_spec, self.render_mode = envs.seat, envs.game_spec, envs.render_mode
        self.metadata, self.spec = envs.metadata, None

    @property
    def dense_weight(self) -> float:
        return self._envs.dense_weight

    def render(self) -> Optional[np.ndarray]:
        """This game's frame (render_mode="rgb_array")."""
        return self._envs._frame(self.index)

    def __repr__(self) -> str:
        return f"game {self.index} of {self._envs!r}"


class FeintSB3VecEnv(VecEnv):
    """See the module's documentation."""

    #: The attributes ``set_attr`` may set, all shared by every game.
    SETTABLE = ("dense_weight",)

    def __init__(self, envs: FeintVecEnv):
        if envs.metadata["autoreset_mode"] != AutoresetMode.SAME_STEP:
            raise ValueError(
                "the SB3 VecEnv needs games that restart in the step that ends an episode\n"
                "  fix: make them with feint.sb3.make_vec, or feint.make_vec(..., autoreset=\"same-step\")"
            )
        self.env = envs
        self._games = [FeintGame(envs, i) for i in range(envs.num_envs)]  # before SB3 asks for render_mode
        super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
        self.game_spec = envs.game_spec
        self.metadata = envs.metadata
        self._actions = None

    def reset(self) -> np.ndarray:
        seeds = [s for s in self._seeds]
        seed = seeds if any(s is not None for s in seeds) else None
        obs, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = _native.to_f32_bytes(actions, self.env._shape, self.env._what)

    def step_wait(self):
        out = self.env._step([self._actions])
        seat = self.env.seat
        infos = [_native.seat_info(out, i, seat, self.env.opponent_seat) for i in range(self.num_envs)]
        done = out["terminated"] | out["truncated"]
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = out["final_obs"][0][i]
            infos[i]["TimeLimit.truncated"] = bool(out["truncated"][i] and not out["terminated"][i])
        return out["obs"][0], out["reward"][:, 0].astype(np.float32), done, infos

    def close(self) -> None:
        self.env.close()

    def get_images(self) -> List[np.ndarray]:
        return list(self.env.render() or [])

    def _indices(self, indices: Indices) -> List[int]:
        chosen = list(self._get_indices(indices))
        for i in chosen:
            if not isinstance(i, (int, np.integer)) or not 0 <= i < self.num_envs:
                raise IndexError(f"indices: {i!r} is not a game of 0 to {self.num_envs - 1}")
        return [int(i) for i in chosen]

    def get_attr(self, attr_name: str, indices: Indices = None) -> List[Any]:
        return [getattr(self._games[i], attr_name) for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Indices = None) -> None:
        chosen = self._indices(indices)
        if attr_name not in self.SETTABLE:
            raise AttributeError(f"set_attr: {attr_name!r} cannot be set; feint's games take {', '.join(self.SETTABLE)}")
        if sorted(set(chosen)) != list(range(self.num_envs)):
            raise ValueError(
                f"set_attr: {attr_name} is shared by all {self.num_envs} games; indices {indices!r} name only some"
                "\n  fix: leave indices out (all games)"
            )
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: Indices = None, **method_kwargs) -> List[Any]:
        return [getattr(self._games[i], method_name)(*method_args, **method_kwargs) for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices: Indices = None) -> List[bool]:
        return [False for _ in self._indices(indices)]

    def __repr__(self) -> str:
        return f"FeintSB3VecEnv({self.env!r})"


def wrap(envs: FeintVecEnv) -> FeintSB3VecEnv:
    """A ``feint.make_vec(..., autoreset="same-step")`` env as an SB3 ``VecEnv``."""
    return FeintSB3VecEnv(envs)


def make_vec(game: str, num_envs: int, **kwargs: Any) -> FeintSB3VecEnv:
    """``feint.make_vec``'s games (same arguments) as an SB3 ``VecEnv``."""
    if "autoreset" in kwargs:
        raise ValueError("autoreset: SB3's VecEnv restarts a game in the step that ends its episode; leave it out")
    return FeintSB3VecEnv(FeintVecEnv(game, num_envs, autoreset=AutoresetMode.SAME_STEP, **kwargs))
