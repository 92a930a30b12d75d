"""A Stable-Baselines3 ``VecEnv`` over feint's Rust-vectorized games, for
``feint.sb3.make_vec(...)`` (this module imports SB3; ``import feint`` does not).

The games restart in the step that ends an episode, as SB3 expects: the
observation returned is the next episode's first one, the last one is in
``infos[i]["terminal_observation"]`` and a time-limit end sets
``infos[i]["TimeLimit.truncated"]``. Each info also holds ``make_vec``'s keys for
that game (``reward_dense``, ``opponent_reward``, ``outcome``, ``won``, ...).
Wrap it in ``VecMonitor`` for episode statistics.
"""

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from . import _native
from .vector import FeintVecEnv


class FeintSB3VecEnv(VecEnv):
    """See the module's documentation."""

    def __init__(self, game, num_envs, **kwargs):
        self.env = FeintVecEnv(game, num_envs, autoreset="same-step", **kwargs)
        super().__init__(num_envs, self.env.single_observation_space, self.env.single_action_space)
        self.game_spec = self.env.game_spec
        self.render_mode = self.env.render_mode
        self._actions = None

    def reset(self):
        seeds = [s for s in self._seeds]
        seed = seeds if any(s is not None for s in seeds) else None
        obs, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions):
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

    def close(self):
        self.env.close()

    def get_images(self):
        return list(self.env.render() or [])

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        setattr(self.env, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        method = getattr(self.env, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]


def make_vec(game, num_envs, **kwargs):
    """``feint.make_vec``'s games as an SB3 ``VecEnv`` (same arguments)."""
    return FeintSB3VecEnv(game, num_envs, **kwargs)
