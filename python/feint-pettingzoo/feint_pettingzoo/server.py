"""Serving a PettingZoo environment to feint: `serve_parallel` for the
parallel API, `serve_aec` for the AEC (turn-based) API. Two of the
environment's agents are feint's two seats; a seat whose agent is given a
victim callable is played by the game itself (feint is told it is
`played_by_game` and ignores that seat's actions), and both seats' rewards
are always reported, which value-diff needs.

A victim is a callable `victim(observation) -> action`, or
`victim(observation, mask) -> action` for a masked discrete space; if it
has a `reset(seed=..., agent=...)` method, that is called at the start of
every episode with the episode's seed and the victim's agent name (for
stateful or seeded victims). A game may offer several victims for a seat as
a dict `{name: victim}`: its hello lists the names, feint picks one by the
player `game:NAME` (passed as $FEINT_VICTIM when it starts the game), and
the first is the default (the player `game`). So one command line serves
every victim, and a trained adversary is evaluated against each by name.

An episode's outcome: by the `outcome` rule if one is given; otherwise
from the final step's rewards (the larger wins, equal ones tie: PettingZoo's
classic games reward +1 / -1 at the end). An episode that ended by
truncation (a time limit) and not by the rules is reported as truncated
(a tie, which feint's training bootstraps rather than treats as terminal).
In a turn-based (AEC) game the seat not to move gets an all-zero mask:
feint then plays on and learns only from its seat's own moves.
"""

import json
import os
import sys
import time
import traceback

import numpy as np

from . import protocol as P


def _space(space):
    """The protocol's action descriptor of a gymnasium space."""
    name = type(space).__name__
    if name == "Box":
        low, high = np.min(space.low), np.max(space.high)
        return {"type": "box", "dim": int(np.prod(space.shape)), "low": float(low), "high": float(high)}
    if name == "Discrete":
        return {"type": "discrete", "n": int(space.n)}
    raise TypeError(f"feint plays Box and Discrete action spaces, not {space}")


def _split(obs):
    """(flat float32 observation, mask or None) from a PettingZoo observation,
    which may be a dict {"observation", "action_mask"}."""
    if isinstance(obs, dict):
        mask = obs.get("action_mask")
        return np.asarray(obs["observation"], dtype=np.float32).ravel(), mask
    return np.asarray(obs, dtype=np.float32).ravel(), None


class _Game:
    """What both APIs share: seats, victims, decoding actions, the outcome, timing."""

    def __init__(self, env, agents, victims, outcome, name, max_steps, obs_of, space_of, stdin, stdout):
        self.env = env
        self.agents = list(agents or env.possible_agents[:2])
        if len(self.agents) != 2:
            raise ValueError(f"feint plays two-player games; name two agents of {env.possible_agents}")
        self.victims = dict(victims or {})
        for a in self.victims:
            if a not in self.agents:
                raise ValueError(f"victim for {a!r}, which is not one of the seats {self.agents}")
        # Named victims: the hello offers their names; $FEINT_VICTIM picks one (default the first).
        named = {a: v for a, v in self.victims.items() if isinstance(v, dict)}
        if len(named) > 1 or any(not v for v in named.values()):
            raise ValueError("named victims ({name: victim}) for one seat, and at least one name")
        offered = [str(n) for v in named.values() for n in v]
        chosen = os.environ.get("FEINT_VICTIM")
        for a, v in named.items():
            if chosen is not None and chosen not in v:
                raise ValueError(f"FEINT_VICTIM={chosen!r} is none of this game's victims {offered}")
            self.victims[a] = v[chosen if chosen is not None else next(iter(v))]
        self.outcome = outcome
        self.spaces = [space_of(a) for a in self.agents]
        self.stdin = stdin or sys.stdin.buffer
        self.stdout = stdout or sys.stdout.buffer
        seats = []
        self.masked = []
        for a, space in zip(self.agents, self.spaces):
            flat, mask = _split(obs_of(a))
            action = _space(space)
            if action["type"] == "discrete":
                action["masked"] = mask is not None
            self.masked.append(mask is not None and action["type"] == "discrete")
            seats.append({"role": a, "obs_dim": int(flat.size), "action": action, "played_by_game": a in self.victims})
        self.seats = seats
        victim_seat = next((i for i, a in enumerate(self.agents) if a in self.victims), None)
        self.hello = P.hello(name or str(env), max_steps, seats, victim_seat, victims=offered)
        self.timing = {"steps": 0, "env_seconds": 0.0, "protocol_seconds": 0.0, "wait_seconds": 0.0}

    def decode(self, seat, values):
        space = self.spaces[seat]
        if self.seats[seat]["action"]["type"] == "discrete":
            return int(values[0])
        return np.asarray(values, dtype=space.dtype).reshape(space.shape)

    def victim_action(self, agent, obs):
        flat, mask = _split(obs)
        victim = self.victims[agent]
        return victim(flat, mask) if mask is not None else victim(flat)

    def reset_victims(self, seed):
        """Each victim's episode hook, if it has one."""
        for agent, victim in self.victims.items():
            hook = getattr(victim, "reset", None)
            if callable(hook):
                hook(seed=seed, agent=agent)

    def frame(self, obs, rewards, done, returns, truncated=False):
        """The O frame. `rewards` are this step's, `returns` the episode's so
        far; `truncated`: the episode ended by a time limit, not its rules."""
        outcome = None
        if done:
            if self.outcome is not None:
                winner = self.outcome({a: returns[i] for i, a in enumerate(self.agents)})
            elif truncated or rewards[0] == rewards[1]:
                winner = None
            else:
                winner = self.agents[0] if rewards[0] > rewards[1] else self.agents[1]
            if winner in (None, "tie"):
                outcome = "truncated" if truncated else "tie"
            else:
                outcome = self.agents.index(winner)
        split = [_split(o) for o in obs]
        masks = [m if self.masked[i] else None for i, (_, m) in enumerate(split)]
        rewards6 = [0.0, 0.0, float(rewards[0]), 0.0, 0.0, float(rewards[1])]
        return P.observation([f for f, _ in split], rewards6, done, outcome, masks)

    def serve(self, reset, step):
        """The request loop: reset(seed) and step(actions) return an O frame's bytes."""
        stdin, stdout = self.stdin, self.stdout
        P.write_frame(stdout, self.hello)
        dims = [s["action"].get("dim", 1) for s in self.seats]
        try:
            while True:
                t0 = time.perf_counter()
                body = P.read_frame(stdin)
                t1 = time.perf_counter()
                self.timing["wait_seconds"] += t1 - t0
                if body is None or body[:1] == P.QUIT:
                    break
                kind = body[:1]
                if kind == P.RESET:
                    if len(body) != 9:
                        raise P.ProtocolError(f"a reset of {len(body)} bytes, not 9")
                    reply = reset(int.from_bytes(body[1:], "little"))
                elif kind == P.STEP:
                    values = np.frombuffer(body, dtype="<f4", offset=1)
                    if values.size != sum(dims):
                        raise P.ProtocolError(f"a step with {values.size} floats, not {sum(dims)}")
                    actions = [self.decode(0, values[: dims[0]]), self.decode(1, values[dims[0]:])]
                    t2 = time.perf_counter()
                    reply = step(actions)
                    self.timing["env_seconds"] += time.perf_counter() - t2
                    self.timing["steps"] += 1
                else:
                    raise P.ProtocolError(f"an unknown message type {kind!r}")
                P.write_frame(stdout, reply)
                self.timing["protocol_seconds"] += time.perf_counter() - t1
        except BaseException as e:  # noqa: BLE001 - every failure goes to feint as an E frame
            traceback.print_exc(file=sys.stderr)
            try:
                P.write_frame(stdout, P.error(f"{type(e).__name__}: {e}"))
            except OSError:
                pass
            sys.exit(1)
        finally:
            path = os.environ.get("FEINT_PZ_TIMING")
            if path:
                t = dict(self.timing)
                t["protocol_seconds"] -= t["env_seconds"]
                with open(f"{path}.{os.getpid()}.json", "w") as f:
                    json.dump(t, f)


def serve_parallel(env, victims=None, agents=None, outcome=None, name=None, max_steps=None, stdin=None, stdout=None):
    """Serves a PettingZoo ParallelEnv until feint says quit.

    env: the environment; agents: its two agents in seat order (default its
    first two possible agents); victims: {agent: callable} for the seats the
    game plays itself; outcome: callable({agent: return}) -> the winning
    agent, or None / "tie" (default: the final step's rewards decide, see
    the module's docs); max_steps: the longest episode (default: the env's
    max_cycles, else 1000)."""
    obs0, _ = env.reset(seed=0)
    max_steps = max_steps or getattr(env.unwrapped, "max_cycles", None) or getattr(env, "max_cycles", 1000)
    game = _Game(env, agents, victims, outcome, name, max_steps, lambda a: obs0[a], env.action_space, stdin, stdout)
    agents = game.agents
    state = {"obs": None, "returns": [0.0, 0.0]}

    def reset(seed):
        obs, _ = env.reset(seed=seed)
        game.reset_victims(seed)
        state["obs"], state["returns"] = obs, [0.0, 0.0]
        return game.frame([obs[a] for a in agents], [0.0, 0.0], False, state["returns"])

    def step(actions):
        obs = state["obs"]
        act = {}
        for i, a in enumerate(agents):
            act[a] = game.victim_action(a, obs[a]) if a in game.victims else actions[i]
        for a in env.agents:  # any further agents idle
            act.setdefault(a, env.action_space(a).sample() * 0)
        obs, rewards, terms, truncs, _ = env.step(act)
        for a in agents:  # a finished agent keeps its last observation
            obs.setdefault(a, state["obs"][a])
        state["obs"] = obs
        r = [float(rewards.get(a, 0.0)) for a in agents]
        state["returns"] = [x + y for x, y in zip(state["returns"], r)]
        done = not env.agents or all(terms.get(a, True) or truncs.get(a, True) for a in agents)
        truncated = done and any(truncs.get(a, False) for a in agents) and not any(terms.get(a, False) for a in agents)
        return game.frame([obs[a] for a in agents], r, done, state["returns"], truncated)

    game.serve(reset, step)


def serve_aec(env, victims=None, agents=None, outcome=None, name=None, max_steps=None, stdin=None, stdout=None):
    """Serves a PettingZoo AECEnv (turn-based) until feint says quit.

    One protocol step is one move of a seat feint plays: the agent to move
    takes its seat's action from the step (the other seat's is ignored),
    then the game plays on — its own seats' moves (victims) and finished
    agents' None — until a seat feint plays is to move or the episode ends.
    Each seat's reward is summed over those moves. Arguments as
    `serve_parallel`; max_steps counts protocol steps."""
    env.reset(seed=0)
    max_steps = max_steps or getattr(env.unwrapped, "max_cycles", None) or 1000
    game = _Game(env, agents, victims, outcome, name, max_steps, env.observe, env.action_space, stdin, stdout)
    agents = game.agents
    state = {"returns": [0.0, 0.0]}

    def finished(a):
        return a not in env.agents or env.terminations.get(a, True) or env.truncations.get(a, True)

    def over():
        return not env.agents or all(finished(a) for a in agents)

    def play_on(r):
        """Moves for the game's seats, other agents and finished agents."""
        while not over():
            a = env.agent_selection
            if finished(a):
                env.step(None)
            elif a in game.victims:
                env.step(game.victim_action(a, env.observe(a)))
            elif a not in agents:
                env.step(env.action_space(a).sample() * 0)
            else:
                return
            for i, s in enumerate(agents):
                r[i] += float(env.rewards.get(s, 0.0))
            note_end()

    def observe_all():
        return [env.observe(a) if a in env.agents else game._last[i] for i, a in enumerate(agents)]

    def note_end():
        """Records how the episode is ending (before finished agents leave env.agents)."""
        if any(env.terminations.get(a, False) for a in agents):
            state["terminated"] = True
        if any(env.truncations.get(a, False) for a in agents):
            state["truncated"] = True

    def truncated():
        """Whether the episode ended by a time limit rather than its rules."""
        return state.get("truncated", False) and not state.get("terminated", False)

    def reset(seed):
        env.reset(seed=seed)
        game.reset_victims(seed)
        state["terminated"] = state["truncated"] = False
        r = [0.0, 0.0]
        play_on(r)
        state["returns"] = r
        game._last = [env.observe(a) for a in agents]
        return game.frame(observe_all(), [0.0, 0.0], over(), state["returns"])

    def step(actions):
        r = [0.0, 0.0]
        if not over():
            a = env.agent_selection
            env.step(actions[agents.index(a)])
            for i, s in enumerate(agents):
                r[i] += float(env.rewards.get(s, 0.0))
            note_end()
            play_on(r)
        state["returns"] = [x + y for x, y in zip(state["returns"], r)]
        obs = observe_all()
        game._last = obs
        done = over()
        return game.frame(obs, r, done, state["returns"], done and truncated())

    game.serve(reset, step)
