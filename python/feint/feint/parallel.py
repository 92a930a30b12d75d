"""``feint.parallel_env``: one game as a PettingZoo ``ParallelEnv``, both seats
played from Python. The agents are named by their roles
(``blocker`` / ``runner``, ``kicker`` / ``keeper``, ``agent0`` / ``agent1`` in the
sumo games, where both seats play the same role). Seeds, rewards, info and the
end of an episode (both agents terminated or both truncated, then no agents)
are those of ``feint.make`` (see ``feint.gym_env``); each agent's info holds its own
``won``.

``max_cycles`` (default 500, the games' own limit) truncates an episode after
that many steps. ``state()`` is the joint observation (seat 0's, then seat
1's), in ``state_space``. ``render_mode="human"`` shows the frames in a window
on ``$DISPLAY``. ``feint.env`` / ``feint.raw_env`` are the same game as an AEC
env (PettingZoo's ``parallel_to_aec``).
"""

from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from . import _checks, _native
from .gym_env import RENDER_FPS, Games, spaces

#: The games' own step limit.
MAX_STEPS = 500


class FeintParallelEnv(Games, ParallelEnv):
    """See the module's documentation and ``feint.parallel_env``."""

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": RENDER_FPS,
        "name": "feint",
        "is_parallelizable": True,
    }

    def __init__(
        self,
        game: str,
        physics: str = "faithful",
        reward: str = "sparse",
        *,
        dense_weight: Optional[float] = None,
        tie_reward: Optional[float] = None,
        mask_seat: Optional[int] = None,
        max_cycles: int = MAX_STEPS,
        render_mode: Optional[str] = None,
        render_size: Tuple[int, int] = (640, 480),
        assets: Optional[str] = None,
    ):
        if not isinstance(game, str):
            raise ValueError(f"game {game!r} is not a game name")
        self.max_cycles = _checks.count(max_cycles, "max_cycles", 1, MAX_STEPS, " (steps per episode)")
        self._physics, self._reward = physics, reward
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
        self.observation_spaces = {a: sp[0] for a, sp in self._spaces.items()}
        self.action_spaces = {a: sp[1] for a, sp in self._spaces.items()}
        dims = self.game_spec["obs_dim"]
        self.state_space = gym.spaces.Box(-np.inf, np.inf, (dims[0] + dims[1],), np.float32)
        self._state = np.zeros(self.state_space.shape, np.float32)
        self._started = False
        self._cycles = 0
        self._rng = np.random.default_rng()

    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self.observation_spaces[self._agent(agent)]

    def action_space(self, agent: str) -> gym.spaces.Box:
        return self.action_spaces[self._agent(agent)]

    def _agent(self, agent):
        if agent not in self._spaces:
            raise ValueError(f"{agent!r} is not an agent of this game; the agents are {', '.join(self.possible_agents)}")
        return agent

    def reset(
        self, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[Dict[str, np.ndarray], Dict[str, Dict[str, Any]]]:
        """Starts an episode: with ``seed`` (0 to 2**64 - 1) episode 0 of ``feint
        match --seed SEED``, without one the next episode."""
        seed = _checks.seed(seed)
        if seed is None and not self._started:
            seed = int(self._rng.integers(2**63))
        obs = self._core.reset([seed])
        self._started = True
        self._cycles = 0
        self.agents = list(self.possible_agents)
        dims = self.game_spec["obs_dim"]
        observations = {a: _native.array(obs[s], "<f4", (dims[s],)) for s, a in enumerate(self.possible_agents)}
        self._state = np.concatenate([observations[a] for a in self.possible_agents])
        return observations, {a: {} for a in self.agents}

    def state(self) -> np.ndarray:
        """The joint observation: seat 0's, then seat 1's (float32, in ``state_space``)."""
        return self._state

    def step(self, actions: Dict[str, Any]):
        """One step with an action for each agent (a dict by agent name)."""
        if not self._started:
            raise RuntimeError("step before the first reset\n  fix: call reset() first")
        if not self.agents:
            raise RuntimeError("step after the episode ended\n  fix: call reset() first")
        unknown = [a for a in actions if a not in self.agents]
        if unknown:
            raise ValueError(
                f"actions for {', '.join(map(repr, unknown))}, which is not an agent of this game; "
                f"the agents are {', '.join(self.possible_agents)}"
            )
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
        self._cycles += 1
        if self._cycles >= self.max_cycles and not (out["terminated"][0] or out["truncated"][0]):
            truncated = {a: True for a in agents}  # max_cycles: the game goes on in Rust until the next reset
        self._state = np.concatenate([obs[a] for a in agents])
        if any(terminated.values()) or any(truncated.values()):
            self.agents = []
        return obs, rewards, terminated, truncated, infos

    def render(self) -> Optional[np.ndarray]:
        """The frame (height x width x 3, uint8) with render_mode="rgb_array";
        with "human", shows it in the window and returns None."""
        return self._frame(0)

    def close(self) -> None:
        self._close_window()
        if self._core is not None:
            self._core.close()

    def __repr__(self) -> str:
        return (
            f"FeintParallelEnv({self._describe()}, agents={self.possible_agents}, max_cycles={self.max_cycles}"
            f"{', closed' if self._core.closed else ''})"
        )
