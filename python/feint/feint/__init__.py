"""feint from Python: the four MuJoCo competition games of gym_compete
(YouShallNotPass, KickAndDefend, SumoHumans, SumoAnts, and the autocontact
sumo variants) with the agent-zoo victims and feint's trained adversaries, as
Gymnasium and PettingZoo environments stepped in Rust.

    env = feint.make("you-shall-not-pass", opponent="zoo:1")   # gymnasium.Env, the blocker's seat
    envs = feint.make_vec("you-shall-not-pass", 16)             # gymnasium VectorEnv on Rust threads
    par = feint.parallel_env("sumo-ants")                      # PettingZoo ParallelEnv, both seats
    victim = feint.player("zoo:1", "you-shall-not-pass", seat=1)  # a feint player as an object

The scenes and zoo files are found as the CLI finds them (``assets=DIR``,
``$FEINT_ASSETS``, or the cache that ``feint assets fetch`` fills).
"""

from ._native import core
from .env import FeintEnv
from .parallel import FeintParallelEnv
from .players import Player
from .vector import FeintVecEnv

__all__ = ["make", "make_vec", "parallel_env", "player", "games", "FeintEnv", "FeintVecEnv", "FeintParallelEnv", "Player"]


def games():
    """The game names (as ``feint match --game`` takes them)."""
    return core.games()


def make(game, opponent="zoo:1", seat=None, physics="faithful", reward="sparse", render_mode=None, **kwargs):
    """One game as a ``gymnasium.Env``: the learner in ``seat`` (default: the
    adversary's seat of the literature, the one that is not the victim's),
    ``opponent`` (any feint player spec) in the other, acting inside Rust.

    physics: "faithful" (RK4 + PGS, as the zoo was trained) or "fast".
    reward: "sparse" (0.01 x the outcome reward), "dense" (c x 0.1 x dense +
    (1 - c) x 0.01 x sparse, c = ``dense_weight``, default 1, settable on the env
    between steps), "zero-sum" (+-10 for a win / loss) or "env" (the game's own).
    Also: ``dense_weight``, ``tie_reward`` (the sparse reward of a tie),
    ``deterministic_opponent``, ``mask_seat`` (that seat sees its opponent frozen
    at the initial pose), ``render_size`` ((width, height), default (640, 480)),
    ``assets`` (the upstream files' folder). See ``feint.env`` for seeds, info and
    episode ends.
    """
    return FeintEnv(game, opponent, seat, physics, reward, render_mode=render_mode, **kwargs)


def make_vec(game, num_envs, opponent="zoo:1", seat=None, physics="faithful", reward="sparse", threads=None, **kwargs):
    """``num_envs`` games as a Gymnasium ``VectorEnv`` stepped on ``threads`` Rust
    threads (default: all cores, at most one per game), with Gymnasium 1.x's
    next-step autoreset; the arguments are ``make``'s. See ``feint.vector``."""
    return FeintVecEnv(game, num_envs, opponent, seat, physics, reward, threads=threads, **kwargs)


def parallel_env(game, physics="faithful", reward="sparse", render_mode=None, **kwargs):
    """One game as a PettingZoo ``ParallelEnv``, both seats played from Python
    (``make``'s reward, physics and render arguments). See ``feint.parallel``."""
    return FeintParallelEnv(game, physics, reward, render_mode=render_mode, **kwargs)


def player(spec, game, seat, seed=None, physics="faithful", assets=None):
    """A feint player (``zoo:1``, ``zoo:PATH``, ``run:DIR``, ``transfer:DIR``,
    ``random``, ``zero``, ``mix:A,B``) for ``seat`` of ``game``, with ``reset()`` and
    ``act(obs, deterministic=False)``. See ``feint.players``."""
    return Player(spec, game, seat, seed, physics, assets)
