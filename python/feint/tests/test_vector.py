"""feint.make_vec: Gymnasium 1.x next-step autoreset, game i equal to
feint.make seeded S + i, and results that do not depend on the threads."""

import unittest

import numpy as np
from gymnasium.vector import AutoresetMode

import feint

GAME = "you-shall-not-pass"


def zeros(n):
    return np.zeros((n, 17), np.float32)


class VectorEnv(unittest.TestCase):
    def test_autoreset_is_next_step_and_each_game_is_the_single_env_seeded_s_plus_i(self):
        n, seed = 3, 40
        envs = feint.make_vec(GAME, n, physics="fast", threads=2)
        self.assertEqual(envs.metadata["autoreset_mode"], AutoresetMode.NEXT_STEP)
        self.assertEqual(envs.observation_space.shape, (n, 380))
        singles = [feint.make(GAME, physics="fast") for _ in range(n)]
        obs, _ = envs.reset(seed=seed)
        single_obs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
        np.testing.assert_array_equal(obs, np.stack(single_obs))
        ended = np.zeros(n, bool)
        restarts = 0
        for _ in range(400):
            obs, reward, terminated, truncated, info = envs.step(zeros(n))
            for i, env in enumerate(singles):
                if ended[i]:
                    # The step after an end starts the next episode: the single env's reset().
                    expected, _ = env.reset()
                    np.testing.assert_array_equal(obs[i], expected)
                    self.assertEqual((reward[i], terminated[i], truncated[i]), (0.0, False, False))
                    restarts += 1
                    continue
                o, r, te, tr, i_info = env.step(np.zeros(17))
                np.testing.assert_array_equal(obs[i], o)
                self.assertEqual((reward[i], terminated[i], truncated[i]), (r, te, tr))
                np.testing.assert_array_equal(info["reward_dense"][i], i_info["reward_dense"])
                self.assertEqual(info["opponent_reward"][i], i_info["opponent_reward"])
                if te or tr:
                    self.assertTrue(info["_outcome"][i])
                    self.assertEqual(info["outcome"][i], i_info["outcome"])
                    np.testing.assert_array_equal(info["final_positions"][i], i_info["final_positions"])
                elif "_outcome" in info:
                    self.assertFalse(info["_outcome"][i])
            ended = terminated | truncated
        self.assertGreaterEqual(restarts, n, "every game should have ended and restarted at least once")

    def test_threads_do_not_change_the_games(self):
        runs = []
        for threads in (1, 2):
            envs = feint.make_vec("sumo-ants", 4, physics="fast", threads=threads, opponent="zoo:1")
            obs, _ = envs.reset(seed=7)
            rng = np.random.default_rng(0)
            trace = [obs]
            for _ in range(50):
                obs, r, te, tr, _ = envs.step(rng.uniform(-1, 1, (4, 8)))
                trace += [obs, r, te, tr]
            runs.append(trace)
        for a, b in zip(*runs):
            np.testing.assert_array_equal(a, b)

    def test_timing_counts_every_games_steps_and_their_time_in_the_game(self):
        envs = feint.make_vec("sumo-ants", 3, physics="fast", threads=2)
        self.assertEqual(envs.timing()["steps"], 0)
        envs.reset(seed=1)
        for _ in range(40):
            envs.step(np.zeros((3, 8), np.float32))
        t = envs.timing()
        self.assertEqual((t["steps"], t["threads"]), (120, 2))
        # The games' own steps are part of step's Rust time, at most all of it on every thread.
        self.assertGreater(t["game_seconds"], 0.0)
        self.assertLessEqual(t["game_seconds"], 2 * t["step_seconds"])

    def test_a_list_of_seeds_seeds_each_game(self):
        envs = feint.make_vec("sumo-ants", 2, physics="fast")
        obs, _ = envs.reset(seed=[5, 9])
        single = feint.make("sumo-ants", physics="fast")
        np.testing.assert_array_equal(obs[1], single.reset(seed=9)[0])
        np.testing.assert_array_equal(obs[0], single.reset(seed=5)[0])


if __name__ == "__main__":
    unittest.main()
