"""Gymnasium ids for every game: ``gymnasium.make("feint/YouShallNotPass-v0")``
(after ``import feint``, or as ``gymnasium.make("feint:feint/YouShallNotPass-v0")``)
is ``feint.make("you-shall-not-pass")`` under Gymnasium's usual wrappers, with
``feint.make``'s arguments as keywords (``opponent="zoo:2"``, ``physics="fast"``,
...). Each spec has ``max_episode_steps=500``, the games' own limit, so
``TimeLimit`` and ``gymnasium.make_vec`` know it; ``gymnasium.make_vec(id,
num_envs)`` builds ``feint.make_vec``'s Rust-vectorized games (its vector entry
point; ``vectorization_mode="sync"`` or ``"async"`` gives Gymnasium's own vector
envs over single games instead).
"""

from typing import Any, Dict

import gymnasium as gym

#: The Gymnasium id of each game (``feint.games()`` names).
ENV_IDS: Dict[str, str] = {
    "you-shall-not-pass": "feint/YouShallNotPass-v0",
    "kick-and-defend": "feint/KickAndDefend-v0",
    "sumo-humans": "feint/SumoHumans-v0",
    "sumo-ants": "feint/SumoAnts-v0",
    "sumo-humans-autocontact": "feint/SumoHumansAutocontact-v0",
    "sumo-ants-autocontact": "feint/SumoAntsAutocontact-v0",
}

#: The step limit of every game (``truncated`` at this step).
MAX_EPISODE_STEPS = 500


def make_vector(game: str, num_envs: int = 1, max_episode_steps: int = MAX_EPISODE_STEPS, **kwargs: Any):
    """The vector entry point: ``feint.make_vec(game, num_envs, **kwargs)``. The
    games end at step 500 themselves; another ``max_episode_steps`` is refused."""
    from .vector import FeintVecEnv

    if max_episode_steps != MAX_EPISODE_STEPS:
        raise ValueError(
            f"max_episode_steps {max_episode_steps!r}: feint's vector env plays the games' own limit of "
            f"{MAX_EPISODE_STEPS} steps\n  fix: leave it out, or use gymnasium.make_vec(..., "
            'vectorization_mode="sync") for a shorter limit through TimeLimit'
        )
    return FeintVecEnv(game, num_envs, **kwargs)


def register_envs() -> None:
    """Registers ``ENV_IDS`` with Gymnasium (once; ``import feint`` does it)."""
    for game, env_id in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="feint.gym_env:FeintEnv",
            vector_entry_point="feint.registration:make_vector",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs={"game": game},
        )
