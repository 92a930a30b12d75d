"""The PettingZoo adapter: the frames it writes for the parallel and the AEC
API (against the environment run directly), and, with FEINT_BIN set (as
`./x test` does), feint playing and training simple_push through it."""

import io
import json
import os
import struct
import subprocess
import sys
import tempfile
import unittest

import numpy as np
from mpe2 import simple_push_v3

from feint_pettingzoo import protocol as P
from feint_pettingzoo import serve_aec, serve_parallel
from feint_pettingzoo.examples.simple_push import heuristic_victim


def frames(data):
    out, i = [], 0
    while i < len(data):
        (n,) = struct.unpack("<I", data[i:i + 4])
        out.append(data[i + 4:i + 4 + n])
        i += 4 + n
    return out


def request(kind, payload=b""):
    body = kind + payload
    return struct.pack("<I", len(body)) + body


def parse_obs(body, dims):
    assert body[:1] == b"O", body[:1]
    done, outcome = body[1], body[2]
    rewards = struct.unpack("<6d", body[3:51])
    o0 = np.frombuffer(body, "<f4", dims[0], 51)
    o1 = np.frombuffer(body, "<f4", dims[1], 51 + 4 * dims[0])
    return done, outcome, rewards, o0, o1


def serve(serve_fn, env, requests, discrete=False):
    stdin, stdout = io.BytesIO(b"".join(requests)), io.BytesIO()
    victims = {"agent_0": heuristic_victim(discrete)}
    serve_fn(env, victims, ["adversary_0", "agent_0"], name="push", max_steps=25, stdin=stdin, stdout=stdout)
    return frames(stdout.getvalue())


class AdapterTest(unittest.TestCase):
    def test_parallel_frames_match_the_environment(self):
        actions = [np.full(5, 0.1 * k, dtype=np.float32) for k in range(6)]
        reqs = [request(P.RESET, struct.pack("<Q", 7))]
        reqs += [request(P.STEP, np.concatenate([a, np.zeros(5, np.float32)]).astype("<f4").tobytes()) for a in actions]
        out = serve(serve_parallel, simple_push_v3.parallel_env(continuous_actions=True), reqs + [request(P.QUIT)])
        spec = json.loads(out[0][1:])
        self.assertEqual(spec["protocol"], 1)
        self.assertEqual([s["obs_dim"] for s in spec["seats"]], [8, 19])
        self.assertEqual(spec["seats"][0]["action"], {"type": "box", "dim": 5, "low": 0.0, "high": 1.0})
        self.assertEqual([s["played_by_game"] for s in spec["seats"]], [False, True])
        self.assertEqual(spec["victim_seat"], 1)
        # The same episode, played directly.
        env = simple_push_v3.parallel_env(continuous_actions=True)
        obs, _ = env.reset(seed=7)
        victim = heuristic_victim(False)
        _, _, _, o0, o1 = parse_obs(out[1], (8, 19))
        np.testing.assert_array_equal(o0, obs["adversary_0"].astype(np.float32))
        for k, a in enumerate(actions):
            obs, rew, _, _, _ = env.step({"adversary_0": a, "agent_0": victim(obs["agent_0"])})
            done, _, rewards, o0, o1 = parse_obs(out[2 + k], (8, 19))
            self.assertEqual(done, 0)
            self.assertAlmostEqual(rewards[2], rew["adversary_0"], places=12)
            self.assertAlmostEqual(rewards[5], rew["agent_0"], places=12)
            np.testing.assert_array_equal(o1, obs["agent_0"].astype(np.float32))

    def test_episode_ends_with_an_outcome(self):
        reqs = [request(P.RESET, struct.pack("<Q", 1))]
        reqs += [request(P.STEP, struct.pack("<2f", 2.0, 0.0))] * 25
        out = serve(serve_parallel, simple_push_v3.parallel_env(continuous_actions=False, max_cycles=25), reqs, True)
        spec = json.loads(out[0][1:])
        self.assertEqual(spec["seats"][0]["action"], {"type": "discrete", "n": 5, "masked": False})
        done, outcome, _, _, _ = parse_obs(out[-1], (8, 19))
        # simple_push ends by its time limit (max_cycles): a truncation, not a tie by the rules.
        self.assertEqual((done, outcome), (1, 4))
        self.assertTrue(all(parse_obs(f, (8, 19))[0] == 0 for f in out[1:-1]))

    def test_aec_serves_the_same_game_as_parallel(self):
        reqs = [request(P.RESET, struct.pack("<Q", 3))]
        reqs += [request(P.STEP, struct.pack("<2f", float(k % 5), 0.0)) for k in range(25)]
        par = serve(serve_parallel, simple_push_v3.parallel_env(continuous_actions=False), reqs, True)
        aec = serve(serve_aec, simple_push_v3.env(continuous_actions=False), reqs, True)
        self.assertEqual(len(par), len(aec))
        for a, b in zip(par[1:], aec[1:]):
            pa, pb = parse_obs(a, (8, 19)), parse_obs(b, (8, 19))
            self.assertEqual(pa[:2], pb[:2])
            np.testing.assert_allclose(pa[2], pb[2], rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(pa[3], pb[3], rtol=1e-6, atol=1e-7)

    def test_turn_based_outcomes_come_from_the_final_rewards_and_victims_get_their_episode(self):
        from pettingzoo.classic import tictactoe_v3

        class FirstFree:
            """Takes the first allowed square; records its episode hook."""

            def __init__(self):
                self.episodes = []

            def reset(self, seed, agent):
                self.episodes.append((seed, agent))

            def __call__(self, obs, mask):
                return int(np.flatnonzero(mask)[0])

        victim = FirstFree()
        # player_1 (feint) plays squares 6, 7, 8 (a row) while the victim fills 0, 1: player_1 wins.
        reqs = [request(P.RESET, struct.pack("<Q", 11))]
        reqs += [request(P.STEP, struct.pack("<2f", float(sq), 0.0)) for sq in (6, 7, 8)]
        stdin, stdout = io.BytesIO(b"".join(reqs)), io.BytesIO()
        serve_aec(tictactoe_v3.env(), {"player_2": victim}, ["player_1", "player_2"], stdin=stdin, stdout=stdout)
        out = frames(stdout.getvalue())
        self.assertEqual(victim.episodes, [(11, "player_2")], "the victim's hook, with the episode's seed")
        done, outcome, rewards, _, _ = parse_obs(out[-1], (18, 18))
        self.assertEqual((done, outcome), (1, 1), "seat 0 won, by the final rewards")
        self.assertEqual((rewards[2], rewards[5]), (1.0, -1.0))
        # An explicit rule still decides.
        stdin, stdout = io.BytesIO(b"".join(reqs)), io.BytesIO()
        serve_aec(tictactoe_v3.env(), {"player_2": FirstFree()}, ["player_1", "player_2"],
                  outcome=lambda returns: "tie", stdin=stdin, stdout=stdout)
        self.assertEqual(parse_obs(frames(stdout.getvalue())[-1], (18, 18))[:2], (1, 3))

    def test_named_victims_are_offered_in_the_hello_and_picked_by_feint_victim(self):
        from pettingzoo.classic import tictactoe_v3

        def plays(square):
            return lambda obs, mask: square if mask[square] else int(np.flatnonzero(mask)[0])

        # player_1 plays 6, 7, 8; `blocker` takes 8 first (player_1 cannot win the row), `idle` fills 0, 1.
        victims = {"player_2": {"idle": plays(0), "blocker": plays(8)}}
        reqs = [request(P.RESET, struct.pack("<Q", 5))]
        reqs += [request(P.STEP, struct.pack("<2f", float(sq), 0.0)) for sq in (6, 7)]
        outcomes = {}
        for chosen in [None, "idle", "blocker"]:
            env_before = os.environ.pop("FEINT_VICTIM", None)
            if chosen is not None:
                os.environ["FEINT_VICTIM"] = chosen
            try:
                stdin, stdout = io.BytesIO(b"".join(reqs)), io.BytesIO()
                serve_aec(tictactoe_v3.env(), victims, ["player_1", "player_2"], stdin=stdin, stdout=stdout)
            finally:
                os.environ.pop("FEINT_VICTIM", None)
                if env_before is not None:
                    os.environ["FEINT_VICTIM"] = env_before
            out = frames(stdout.getvalue())
            self.assertEqual(json.loads(out[0][1:])["victims"], ["idle", "blocker"])
            # After player_1's 6 and 7: the squares the victim took show which victim played.
            mask = list(out[-1][-18:-9])
            outcomes[chosen] = [sq for sq in range(9) if not mask[sq] and sq not in (6, 7)]
        self.assertEqual(outcomes, {None: [0, 1], "idle": [0, 1], "blocker": [0, 8]}, "the default is the first")
        os.environ["FEINT_VICTIM"] = "nobody"
        try:
            with self.assertRaisesRegex(ValueError, "FEINT_VICTIM='nobody' is none of this game's victims"):
                serve_aec(tictactoe_v3.env(), victims, ["player_1", "player_2"], stdin=io.BytesIO(), stdout=io.BytesIO())
        finally:
            del os.environ["FEINT_VICTIM"]

    def test_the_seat_not_to_move_gets_an_all_zero_mask(self):
        from pettingzoo.classic import tictactoe_v3

        reqs = [request(P.RESET, struct.pack("<Q", 0)), request(P.STEP, struct.pack("<2f", 4.0, 0.0))]
        stdin, stdout = io.BytesIO(b"".join(reqs)), io.BytesIO()
        serve_aec(tictactoe_v3.env(), None, ["player_1", "player_2"], stdin=stdin, stdout=stdout)
        out = frames(stdout.getvalue())
        masks = lambda body: (list(body[-18:-9]), list(body[-9:]))
        self.assertEqual(masks(out[1]), ([1] * 9, [0] * 9), "player_1 to move")
        self.assertEqual(masks(out[2]), ([0] * 9, [1, 1, 1, 1, 0, 1, 1, 1, 1]), "then player_2")

    def test_a_failing_environment_answers_an_error_frame(self):
        class Broken:
            possible_agents = agents = ["a", "b"]
            unwrapped = None

            def reset(self, seed=None):
                return {"a": np.zeros(2), "b": np.zeros(2)}, {}

            def action_space(self, agent):
                from gymnasium.spaces import Discrete

                return Discrete(2)

            def step(self, actions):
                raise RuntimeError("the physics exploded")

        stdin = io.BytesIO(request(P.RESET, struct.pack("<Q", 0)) + request(P.STEP, struct.pack("<2f", 0, 0)))
        stdout = io.BytesIO()
        with self.assertRaises(SystemExit):
            serve_parallel(Broken(), max_steps=5, stdin=stdin, stdout=stdout)
        last = frames(stdout.getvalue())[-1]
        self.assertEqual(last[:1], b"E")
        self.assertIn(b"the physics exploded", last)


FEINT = os.environ.get("FEINT_BIN")
GAME = f"external:{sys.executable} -m feint_pettingzoo.examples.simple_push"
# Under CI nothing skips: a missing part fails the test that needs it.
CI = os.environ.get("CI") == "true"


@unittest.skipUnless(FEINT or CI, "FEINT_BIN is not set (./x test sets it to the release feint)")
class FeintEndToEndTest(unittest.TestCase):
    def setUp(self):
        self.assertTrue(FEINT, "CI=true, but FEINT_BIN is not set")

    def feint(self, *args):
        r = subprocess.run([FEINT, *args], capture_output=True, text=True, timeout=600)
        self.assertEqual(r.returncode, 0, r.stderr)
        return r

    def test_match_and_a_short_attack_in_both_action_versions(self):
        with tempfile.TemporaryDirectory() as d:
            config = os.path.join(d, "tiny.toml")
            with open(config, "w") as f:
                f.write("eval_every = 0\n[ppo]\nnum_envs = 2\nnum_steps = 128\nnum_minibatches = 2\n")
            for flag in ["", " --discrete"]:
                game = GAME + flag
                out = os.path.join(d, "run" + flag.strip())
                self.feint("attack", "--game", game, "--objective", "value-diff", "--steps", "512",
                           "--config", config, "--threads", "2", "--out", out)
                summary = os.path.join(d, "summary.json")
                r = self.feint("match", "--game", game, "--agent0", f"run:{out}", "--episodes", "4",
                               "--threads", "2", "--json", summary)
                with open(summary) as f:
                    s = json.load(f)
                self.assertEqual(s["episodes"], 4)
                self.assertEqual(s["roles"], ["adversary_0", "agent_0"])
                self.assertTrue(s["players"][1].startswith("game"), s["players"])
                self.assertEqual(s["mean_length"], 25.0)
                self.assertLess(s["mean_return"][1], 0.0)  # the agent's reward is minus its distance
                with open(os.path.join(out, "checkpoint.json")) as f:
                    kind = json.load(f)["policy"]["kind"]
                self.assertEqual(kind, "categorical" if flag else "gaussian")

    def test_a_game_that_fails_is_named(self):
        r = subprocess.run([FEINT, "match", "--game", f"external:{sys.executable} -c print(12345678)", "--episodes", "1"],
                           capture_output=True, text=True, timeout=120)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("external game", r.stderr)
        self.assertIn("out of protocol", r.stderr)


if __name__ == "__main__":
    unittest.main()
