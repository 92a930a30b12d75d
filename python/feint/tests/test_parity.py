"""A Python episode is the episode `feint match` plays with the same seeds and
players: outcomes, lengths and final positions of several episodes per game,
for feint.make (a stochastic zoo opponent against a zero learner, both seats
deterministic zoo players, and a stochastic feint.player drawing from the
episode's RNG in either seat), feint.make_vec and feint.parallel_env."""

import csv
import os
import subprocess
import tempfile
import unittest

import numpy as np

import feint
from common import GAMES4, feint_bin

EPISODES, SEED = 3, 7


def cli_match(game, players, deterministic=False):
    """(outcome, length, final positions) of each episode `feint match` plays."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "episodes.csv")
        cmd = [feint_bin(), "match", "--game", game, "--agent0", players[0], "--agent1", players[1]]
        cmd += ["--episodes", str(EPISODES), "--seed", str(SEED), "--threads", "1", "--episodes-out", out]
        subprocess.run(cmd + (["--deterministic"] if deterministic else []), check=True, capture_output=True)
        with open(out) as f:
            rows = list(csv.DictReader(f))
    return [
        (r["outcome"], int(r["length"]), [float(r[k]) for k in ("x0", "y0", "z0", "x1", "y1", "z1")]) for r in rows
    ]


def python_episodes(env, act, reset=lambda: None):
    """The same from a feint.make env, the learner's action from act(obs);
    reset() runs at each episode's start (a player's memory)."""
    episodes = []
    for e in range(EPISODES):
        obs, _ = env.reset(seed=SEED if e == 0 else None)
        reset()
        while True:
            obs, _, terminated, truncated, info = env.step(act(obs))
            if terminated or truncated:
                episodes.append((info["outcome"], info["episode_length"], info["final_positions"].ravel().tolist()))
                break
    return episodes


class CliParity(unittest.TestCase):
    def test_make_against_a_stochastic_zoo_opponent_plays_the_match(self):
        for game in GAMES4:
            with self.subTest(game=game):
                env = feint.make(game, opponent="zoo:1")
                players = ["zoo:1", "zoo:1"]
                players[env.seat] = "zero"
                zero = np.zeros(env.action_space.shape, np.float32)
                self.assertEqual(python_episodes(env, lambda obs: zero), cli_match(game, players))

    def test_deterministic_players_in_both_seats_play_the_match(self):
        for game in GAMES4:
            with self.subTest(game=game):
                expected = cli_match(game, ["zoo:1", "zoo:1"], deterministic=True)
                env = feint.make(game, opponent="zoo:1", deterministic_opponent=True)
                learner = feint.player("zoo:1", game, env.seat)
                act = lambda obs: learner.act(obs, deterministic=True)  # noqa: E731
                self.assertEqual(python_episodes(env, act, learner.reset), expected)
                # Both seats from Python: the parallel env with two players.
                par = feint.parallel_env(game)
                players = [feint.player("zoo:1", game, s) for s in (0, 1)]
                episodes = []
                for e in range(EPISODES):
                    obs, _ = par.reset(seed=SEED if e == 0 else None)
                    for p in players:
                        p.reset()
                    while par.agents:
                        actions = {a: players[s].act(obs[a], True) for s, a in enumerate(par.possible_agents)}
                        obs, _, _, _, infos = par.step(actions)
                    info = infos[par.possible_agents[0]]
                    episodes.append((info["outcome"], info["episode_length"], info["final_positions"].ravel().tolist()))
                self.assertEqual(episodes, expected)

    def test_stochastic_players_drawing_from_the_episode_play_the_match(self):
        for game in GAMES4:
            expected = cli_match(game, ["zoo:1", "zoo:1"])  # both seats sampled
            for seat in (0, 1):  # the Python player before and after the opponent in the draw order
                with self.subTest(game=game, seat=seat):
                    env = feint.make(game, opponent="zoo:1", seat=seat)
                    learner = feint.player("zoo:1", game, seat)
                    act = lambda obs: learner.act(obs, draw_from=env)  # noqa: E731
                    self.assertEqual(python_episodes(env, act, learner.reset), expected)
            with self.subTest(game=game, view="parallel_env"):
                par = feint.parallel_env(game)
                players = [feint.player("zoo:1", game, s) for s in (0, 1)]
                episodes = []
                for e in range(EPISODES):
                    obs, _ = par.reset(seed=SEED if e == 0 else None)
                    for p in players:
                        p.reset()
                    while par.agents:
                        # Seat 0 first, as the match draws them.
                        actions = {a: players[s].act(obs[a], draw_from=par) for s, a in enumerate(par.possible_agents)}
                        obs, _, _, _, infos = par.step(actions)
                    info = infos[par.possible_agents[0]]
                    episodes.append((info["outcome"], info["episode_length"], info["final_positions"].ravel().tolist()))
                self.assertEqual(episodes, expected)
        # The vector env: game i's episode RNG is (envs, i); game 0 plays seed SEED's first episode.
        envs = feint.make_vec("sumo-ants", 2, opponent="zoo:1", threads=2)
        players = [feint.player("zoo:1", "sumo-ants", envs.seat) for _ in range(2)]
        obs, _ = envs.reset(seed=SEED)
        while True:
            actions = np.stack([players[i].act(obs[i], draw_from=(envs, i)) for i in range(2)])
            obs, _, te, tr, info = envs.step(actions)
            if te[0] or tr[0]:
                got = (info["outcome"][0], int(info["episode_length"][0]), info["final_positions"][0].ravel().tolist())
                break
        self.assertEqual(got, expected[0])  # expected: sumo-ants, the last game of GAMES4
        with self.assertRaisesRegex(ValueError, "draw_from"):
            feint.player("zoo:1", "sumo-ants", 0).act(np.zeros(137), draw_from="env")
        with self.assertRaisesRegex(ValueError, "game 2 is not one of the env's 2 games"):
            players[0].act(obs[0], draw_from=(envs, 2))

    def test_make_vec_game_i_plays_the_match_seeded_s_plus_i(self):
        game = "sumo-ants"
        envs = feint.make_vec(game, 2, opponent="zoo:1", threads=2)
        players = ["zoo:1", "zoo:1"]
        players[envs.seat] = "zero"
        expected = cli_match(game, players)  # seed SEED: game 0 of the vector env
        envs.reset(seed=SEED)
        got = []
        while len(got) < EPISODES:
            _, _, te, tr, info = envs.step(np.zeros((2, 8), np.float32))
            if te[0] or tr[0]:
                got.append((info["outcome"][0], int(info["episode_length"][0]), info["final_positions"][0].ravel().tolist()))
        self.assertEqual(got, expected)


if __name__ == "__main__":
    unittest.main()
