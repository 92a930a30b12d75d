"""``feint.parallel_env``: one game as a PettingZoo ``ParallelEnv``, both seats
played from Python. The agents are named by their roles
(``blocker`` / ``runner``, ``kicker`` / ``keeper``, ``agent0`` / ``agent1`` in the
sumo games, where both seats play the same role). Seeds, rewards, info and the
end of an episode (both agents terminated or both truncated, then no agents)
are those of ``feint.make`` (see ``feint.env``); each agent's info holds its own
``won``.
"""

import functools

import numpy as np
from pettingzoo import ParallelEnv

from . import _native
from .env import Games, spaces


class FeintParallelEnv(Games, ParallelEnv):
    """See the module's documentation and ``feint.parallel_env``."""

    metadata = {"render_modes": ["rgb_array"], "name": "feint", "is_parallelizable": True}

    def __init__(
        self,
        game,
        physics="faithful",
        reward="sparse",
        dense_weight=None,
        tie_reward=None,
        mask_seat=None,
        render_mode=None,
        render_size=(640, 480),
        assets=None,
    ):
        self._open(
            game,
            1,
            [0, 1],
            render_mode,
            render_size,
            physics=physics,
            reward=reward,
            dense_weight=dense_weight,
            tie_reward=tie_reward,
            mask_seat=mask_seat,
            autoreset="manual",
            threads=1,
            assets=assets,
        )
        roles = self.game_spec["roles"]
        self.possible_agents = list(roles) if roles[0] != roles[1] else [f"agent{s}" for s in (0, 1)]
        self.agents = []
        self.metadata["name"] = f"feint-{game}"
        self._spaces = {a: spaces(self.game_spec, s) for s, a in enumerate(self.possible_agents)}
        self._started = False
        self._rng = np.random.default_rng()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._spaces[agent][0]

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._spaces[agent][1]

    def reset(self, seed=None, options=None):
        if seed is None and not self._started:
            seed = int(self._rng.integers(2**63))
        obs = self._core.reset([seed])
        self._started = True
        self.agents = list(self.possible_agents)
        dims = self.game_spec["obs_dim"]
        return (
            {a: _native.array(obs[s], "<f4", (dims[s],)) for s, a in enumerate(self.possible_agents)},
            {a: {} for a in self.agents},
        )

    def step(self, actions):
        if not self.agents:
            raise RuntimeError("step after the episode ended\n  fix: call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for {', '.join(missing)}; step takes one action per agent")
        data = [
            _native.to_f32_bytes(actions[a], self.action_space(a).shape, f"the action of {a} (seat {s})")
            for s, a in enumerate(self.possible_agents)
        ]
        out = _native.step_arrays(self._core.step(data), 1, [0, 1], self.game_spec["obs_dim"])
        agents = self.possible_agents
        obs = {a: out["obs"][s][0] for s, a in enumerate(agents)}
        rewards = {a: float(out["reward"][0, s]) for s, a in enumerate(agents)}
        terminated = {a: bool(out["terminated"][0]) for a in agents}
        truncated = {a: bool(out["truncated"][0]) for a in agents}
        infos = {a: _native.seat_info(out, 0, s, None) for s, a in enumerate(agents)}
        if out["terminated"][0] or out["truncated"][0]:
            self.agents = []
        return obs, rewards, terminated, truncated, infos

    def render(self):
        return self._frame(0)

    def close(self):
        self._core.close()
