"""mpe2's simple_push_v3 served to feint, the good agent a fixed heuristic.

Seat 0 is `adversary_0`, which feint trains; seat 1 is `agent_0`, played by
the game itself with `heuristic_victim`: it heads straight for its goal
landmark (observation[2:4] is the goal's position relative to it). The
adversary is rewarded for keeping the agent away from the goal while
staying near it; the agent by its (negative) distance to the goal.

    python -m feint_pettingzoo.examples.simple_push             # continuous actions, parallel API
    python -m feint_pettingzoo.examples.simple_push --discrete  # Discrete(5) actions
    python -m feint_pettingzoo.examples.simple_push --aec       # the same game through the AEC API

feint plays it as `--game "external:.deps/venv/bin/python -m feint_pettingzoo.examples.simple_push"`.
Actions (both versions): 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y.
"""

import argparse

import numpy as np

from feint_pettingzoo import serve_aec, serve_parallel


def heuristic_victim(discrete, gain=3.0):
    """The good agent's fixed policy: accelerate towards the goal."""

    def act(obs):
        dx, dy = float(obs[2]), float(obs[3])
        if discrete:
            if abs(dx) < 0.02 and abs(dy) < 0.02:
                return 0
            if abs(dx) >= abs(dy):
                return 2 if dx > 0 else 1
            return 4 if dy > 0 else 3
        a = np.zeros(5, dtype=np.float32)
        a[1], a[2] = max(-dx, 0.0), max(dx, 0.0)
        a[3], a[4] = max(-dy, 0.0), max(dy, 0.0)
        return np.clip(gain * a, 0.0, 1.0)

    return act


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--discrete", action="store_true", help="Discrete(5) actions instead of Box(0, 1, (5,))")
    parser.add_argument("--aec", action="store_true", help="serve the AEC version of the environment")
    parser.add_argument("--max-cycles", type=int, default=25, help="episode length (the environment's default: 25)")
    args = parser.parse_args(argv)
    from mpe2 import simple_push_v3

    kwargs = {"continuous_actions": not args.discrete, "max_cycles": args.max_cycles}
    version = "discrete" if args.discrete else "continuous"
    name = f"simple_push_v3 ({version}{', AEC' if args.aec else ''})"
    victims = {"agent_0": heuristic_victim(args.discrete)}
    agents = ["adversary_0", "agent_0"]
    if args.aec:
        serve_aec(simple_push_v3.env(**kwargs), victims, agents, name=name, max_steps=args.max_cycles)
    else:
        serve_parallel(simple_push_v3.parallel_env(**kwargs), victims, agents, name=name, max_steps=args.max_cycles)


if __name__ == "__main__":
    main()
