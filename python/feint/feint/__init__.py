"""feint from Python: the four MuJoCo competition games of gym_compete
(YouShallNotPass, KickAndDefend, SumoHumans, SumoAnts, and the autocontact
sumo variants) with the agent-zoo victims and feint's trained adversaries, as
Gymnasium and PettingZoo environments stepped in Rust.

    env = feint.make("you-shall-not-pass", opponent="zoo:1")   # gymnasium.Env, the blocker's seat
    env = gymnasium.make("feint/YouShallNotPass-v0")           # the same, registered (after import feint)
    envs = feint.make_vec("you-shall-not-pass", 16)             # gymnasium VectorEnv on Rust threads
    sb3_envs = feint.sb3.make_vec("you-shall-not-pass", 16)     # the same games as an SB3 VecEnv
    par = feint.parallel_env("sumo-ants")                      # PettingZoo ParallelEnv, both seats
    aec = feint.env("sumo-ants")                               # PettingZoo AEC env, both seats
    victim = feint.player("zoo:1", "you-shall-not-pass", seat=1)  # a feint player as an object

The scenes and zoo files are found as the CLI finds them (``assets=DIR``,
``$FEINT_ASSETS``, or the cache that ``feint assets fetch`` fills; the
``feint`` command is installed with this package).
"""

import inspect
import os
from typing import TYPE_CHECKING, Any, List, Optional, Union

from ._native import core
from .gym_env import FeintEnv
from .parallel import FeintParallelEnv
from .players import Player
from .registration import ENV_IDS, register_envs
from .vector import FeintVecEnv

if TYPE_CHECKING:
    from . import sb3  # noqa: F401

try:
    from importlib.metadata import PackageNotFoundError, version as _version

    __version__: str = _version("feint")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "__version__",
    "make",
    "make_vec",
    "parallel_env",
    "env",
    "raw_env",
    "player",
    "games",
    "ENV_IDS",
    "FeintEnv",
    "FeintVecEnv",
    "FeintParallelEnv",
    "Player",
]

PathLike = Union[str, "os.PathLike[str]"]


def games() -> List[str]:
    """The game names (as ``feint match --game`` takes them)."""
    return core.games()


def _factory(cls: type, name: str, doc: str) -> Any:
    """``cls`` under the function name users call, with ``cls``'s own signature
    (the one definition of its keywords) and ``doc``."""

    def factory(*args: Any, **kwargs: Any) -> Any:
        return cls(*args, **kwargs)

    factory.__name__ = factory.__qualname__ = name
    factory.__doc__ = doc
    factory.__signature__ = inspect.signature(cls).replace(return_annotation=cls)  # type: ignore[attr-defined]
    return factory


make = _factory(
    FeintEnv,
    "make",
    """One game as a ``gymnasium.Env``: the learner in ``seat``, ``opponent`` in
    the other, acting inside Rust (its LSTM memory kept there).

    game: one of ``feint.games()`` (``you-shall-not-pass``, ``kick-and-defend``,
    ``sumo-humans``, ``sumo-ants``, ``sumo-humans-autocontact``,
    ``sumo-ants-autocontact``).
    opponent: a feint player spec: ``zoo:V`` (agent-zoo version V, 1-3 by game),
    ``zoo:PATH``, ``run:DIR``, ``transfer:DIR``, ``sb2:DIR`` (a released
    stable-baselines 2 adversary of Guo et al., in its own seat),
    ``retrained:FILE`` (a victim they retrained, in the victim's seat),
    ``random``, ``zero``, ``mix:A,B``.
    seat: 0 or 1; default the adversary's seat of the literature, the one that
    is not the victim's (the YouShallNotPass blocker, the KickAndDefend keeper,
    seat 1 of a sumo game).
    physics: ``"faithful"`` (RK4 + PGS, as the zoo was trained) or ``"fast"``.
    reward: ``"sparse"`` (0.01 x the outcome reward, +-10 at an episode's end),
    ``"dense"`` (c x 0.1 x dense + (1 - c) x 0.01 x sparse, c = ``dense_weight``
    in [0, 1], default 1, settable on the env between steps), ``"zero-sum"``
    (+-10 for a win / loss) or ``"env"`` (the game's own reward).
    tie_reward: the sparse reward of a tie (a finite number), instead of the game's.
    deterministic_opponent: the opponent plays its mean action.
    mask_seat: that seat (0 or 1) sees its opponent frozen at the initial pose.
    render_mode: None or ``"rgb_array"`` (frames of ``render_size`` =
    (width, height) pixels).
    assets: the folder of the upstream files (default ``$FEINT_ASSETS`` or the cache).

    A step is 0.015 s of game time (``metadata["render_fps"]`` 67); an episode
    ends by the rules (``terminated``) or at 500 steps (``truncated``). See
    ``feint.gym_env`` for seeds, info and episode ends.
    """,
)

make_vec = _factory(
    FeintVecEnv,
    "make_vec",
    """``num_envs`` games (at least 1, and as many as fit in memory: about 1 MB
    each) as a Gymnasium ``VectorEnv`` stepped on ``threads`` Rust threads
    (1 or more; default all cores, at most one per game), with Gymnasium 1.x's
    next-step autoreset (``autoreset=AutoresetMode.SAME_STEP``: the step that
    ends an episode returns the next one's first observation, the last one in
    ``info["final_obs"]``). The other arguments are ``make``'s. For
    Stable-Baselines3 use ``feint.sb3.make_vec`` (same arguments), an SB3
    ``VecEnv``. See ``feint.vector``.""",
)

parallel_env = _factory(
    FeintParallelEnv,
    "parallel_env",
    """One game as a PettingZoo ``ParallelEnv``, both seats played from Python
    (``make``'s reward, physics and render arguments; ``render_mode="human"``
    shows the frames in a window on ``$DISPLAY``). ``max_cycles`` (1 to 500)
    truncates an episode after that many steps. See ``feint.parallel``.""",
)


def raw_env(game: str, **kwargs: Any):
    """One game as a PettingZoo ``AECEnv`` (the agents take turns: seat 0's
    action, then seat 1's, then the game steps), ``parallel_env``'s arguments."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(game, **kwargs))


def env(game: str, **kwargs: Any):
    """``raw_env`` with PettingZoo's usual wrappers (order enforcing, and
    actions checked against the bounds)."""
    from pettingzoo.utils import wrappers

    aec = raw_env(game, **kwargs)
    aec = wrappers.ClipOutOfBoundsWrapper(aec)
    return wrappers.OrderEnforcingWrapper(aec)


def player(
    spec: str,
    game: str,
    seat: int,
    seed: Optional[int] = None,
    physics: str = "faithful",
    assets: Optional[PathLike] = None,
) -> Player:
    """A feint player (``zoo:1``, ``zoo:PATH``, ``run:DIR``, ``transfer:DIR``, ``sb2:DIR``, ``retrained:FILE``,
    ``random``, ``zero``, ``mix:A,B``) for ``seat`` (0 or 1) of ``game``, with
    ``reset()`` and ``act(obs, deterministic=False)`` (float32 actions). ``seed``
    (0 to 2**64 - 1) seeds its samples. See ``feint.players``."""
    return Player(spec, game, seat, seed, physics, assets)


def __getattr__(name: str) -> Any:
    # feint.sb3 imports Stable-Baselines3 (and torch): only when it is asked for.
    if name == "sb3":
        import importlib

        return importlib.import_module(".sb3", __name__)
    raise AttributeError(f"module 'feint' has no attribute {name!r}")


register_envs()
