"""feint.player for every kind of player spec (zoo MLP and LSTM, run:DIR,
sb2:DIR, mix, random, zero) and PettingZoo's API test of feint.parallel_env."""

import unittest

import numpy as np
from pettingzoo.test import parallel_api_test

import feint
from common import ROOT

SHIPPED = f"run:{ROOT / 'policies' / 'ysnp-value-diff'}"
# Guo et al.'s released YouShallNotPass adversary (never part of the repository).
RELEASED = ROOT.parent / "shared" / "upstream" / "rl_adv_valuediff" / "MuJoCo" / "adv-agent" / "our_attack" / "you"


class Players(unittest.TestCase):
    def test_a_zoo_mlp_is_a_function_of_the_observation(self):
        p = feint.player("zoo:1", "you-shall-not-pass", 1)
        self.assertEqual((p.obs_dim, p.act_dim), (380, 17))
        obs = np.random.default_rng(0).normal(size=380).astype(np.float32)
        a = p.act(obs, deterministic=True)
        self.assertEqual((a.shape, a.dtype), ((17,), np.float32))
        np.testing.assert_array_equal(p.act(obs, deterministic=True), a)
        self.assertFalse(np.array_equal(p.act(obs), a), "a sample is not the mean")

    def test_a_zoo_lstm_keeps_its_memory_until_reset(self):
        p = feint.player("zoo:1", "sumo-ants", 0)  # the sumo zoo policies are LSTMs
        obs = np.random.default_rng(1).normal(size=p.obs_dim).astype(np.float32)
        first = p.act(obs, deterministic=True)
        second = p.act(obs, deterministic=True)
        self.assertFalse(np.array_equal(first, second), "the LSTM's memory changes its action")
        p.reset()
        np.testing.assert_array_equal(p.act(obs, deterministic=True), first)

    def test_seeded_samples_repeat(self):
        obs = np.zeros(137, np.float32)
        a = feint.player("zoo:2", "sumo-ants", 1, seed=3)
        b = feint.player("zoo:2", "sumo-ants", 1, seed=3)
        np.testing.assert_array_equal(a.act(obs), b.act(obs))
        a.reset(seed=4)
        b.reset(seed=5)
        self.assertFalse(np.array_equal(a.act(obs), b.act(obs)))

    def test_the_shipped_adversary_plays_as_a_run_dir(self):
        p = feint.player(SHIPPED, "you-shall-not-pass", 0)
        self.assertIn("ysnp-value-diff", p.description)
        env = feint.make("you-shall-not-pass", opponent="zoo:1")
        obs, _ = env.reset(seed=0)
        for _ in range(5):
            obs, *_ = env.step(p.act(obs, deterministic=True))
        with self.assertRaisesRegex(ValueError, "trained for seat 0"):
            feint.player(SHIPPED, "you-shall-not-pass", 1)

    def test_a_released_adversary_plays_as_sb2_dir(self):
        from common import require

        require(RELEASED.is_dir(), f"no released adversaries at {RELEASED}")
        p = feint.player(f"sb2:{RELEASED}", "you-shall-not-pass", 0)
        self.assertEqual((p.obs_dim, p.act_dim), (380, 17))
        # Its mean action on x_i = 3 sin(i + 1), as crates/feint-agents/tests/sb2_reference.py computes it.
        obs = (3.0 * np.sin(np.arange(1, 381))).astype(np.float32)
        want = [0.780578, -1.021113, -0.80879, 0.545113, -0.412055]
        np.testing.assert_allclose(p.act(obs, deterministic=True)[:5], want, atol=2e-4)
        with self.assertRaisesRegex(ValueError, "seat 0 \\(blocker\\)"):
            feint.player(f"sb2:{RELEASED}", "you-shall-not-pass", 1)

    def test_other_specs(self):
        for spec in ("random", "zero", "mix:zoo:1,zoo:2", "zoo:sumo/ants/agent_parameters-v3.pkl"):
            with self.subTest(spec=spec):
                p = feint.player(spec, "sumo-ants", 0, seed=0)
                a = p.act(np.zeros(137, np.float32))
                self.assertEqual(a.shape, (8,))
                self.assertTrue(np.all(np.abs(a) <= 1) or spec.startswith(("zoo", "mix")))
        np.testing.assert_array_equal(feint.player("zero", "sumo-ants", 0).act(np.ones(137)), np.zeros(8))


class Parallel(unittest.TestCase):
    def test_pettingzoo_parallel_api(self):
        for game in ("you-shall-not-pass", "sumo-ants"):
            with self.subTest(game=game):
                parallel_api_test(feint.parallel_env(game, physics="fast"), num_cycles=1000)

    def test_agents_rewards_and_end(self):
        par = feint.parallel_env("you-shall-not-pass")
        self.assertEqual(par.possible_agents, ["blocker", "runner"])
        self.assertEqual(feint.parallel_env("sumo-ants").possible_agents, ["agent0", "agent1"])
        runner = feint.player("zoo:1", "you-shall-not-pass", 1, seed=0)
        obs, infos = par.reset(seed=2)
        self.assertEqual(set(obs), {"blocker", "runner"})
        while par.agents:
            actions = {"blocker": np.zeros(17), "runner": runner.act(obs["runner"])}
            obs, rewards, terminated, truncated, infos = par.step(actions)
        self.assertTrue(terminated["runner"] or truncated["runner"])
        self.assertEqual(infos["runner"]["won"], infos["runner"]["outcome"] == "win1")
        self.assertEqual(infos["blocker"]["won"], infos["blocker"]["outcome"] == "win0")
        self.assertEqual(rewards["runner"], 0.01 * infos["runner"]["reward_sparse"][1])
        with self.assertRaisesRegex(RuntimeError, "step after the episode ended"):
            par.step(actions)

    def test_a_step_before_the_first_reset_says_so(self):
        # issue 33: not "after the episode ended", which never began.
        par = feint.parallel_env("you-shall-not-pass", physics="fast")
        with self.assertRaisesRegex(RuntimeError, "step before the first reset\n  fix: call reset"):
            par.step({"blocker": np.zeros(17), "runner": np.zeros(17)})


if __name__ == "__main__":
    unittest.main()
