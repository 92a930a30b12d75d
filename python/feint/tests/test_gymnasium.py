"""feint.make: Gymnasium's checker on every game, episode ends, info and the
reward shaping options."""

import unittest
import warnings

import numpy as np
from gymnasium.utils.env_checker import check_env

import feint


def play_to_end(env, action=None, seed=0):
    obs, _ = env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape, np.float32)
    steps = []
    while True:
        step = env.step(zero if action is None else action)
        steps.append(step)
        if step[2] or step[3]:
            return steps


class GymnasiumEnv(unittest.TestCase):
    def test_check_env_passes_on_every_game(self):
        for game in feint.games():
            with self.subTest(game=game), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # unbounded observations, no registered spec
                env = feint.make(game)
                check_env(env)
                env.close()

    def test_spaces_and_default_seat_are_the_games(self):
        env = feint.make("you-shall-not-pass")
        self.assertEqual(env.seat, 0)  # the blocker attacks the runner
        self.assertEqual(env.observation_space.shape, (380,))
        self.assertEqual(env.action_space.shape, (17,))
        self.assertEqual(feint.make("kick-and-defend").seat, 1)  # the keeper attacks the kicker
        self.assertEqual(feint.make("sumo-ants", seat=0).observation_space.shape, (137,))

    def test_a_won_episode_terminates_with_its_outcome_in_info(self):
        env = feint.make("you-shall-not-pass", opponent="zoo:1")
        steps = play_to_end(env)  # a limp blocker: the runner passes
        obs, reward, terminated, truncated, info = steps[-1]
        self.assertTrue(terminated and not truncated)
        self.assertEqual(info["outcome"], "win1")
        self.assertFalse(info["won"])
        self.assertEqual(info["episode_length"], len(steps))
        self.assertEqual(info["final_positions"].shape, (2, 3))
        self.assertEqual(reward, 0.01 * info["reward_sparse"][0])
        self.assertEqual(info["opponent_reward"], 0.01 * info["reward_sparse"][1])
        self.assertEqual(info["reward_sparse"].tolist(), [-1000.0, 1000.0])
        for _, r, _, _, i in steps[:-1]:
            self.assertNotIn("outcome", i)
            self.assertEqual(r, 0.0)
        returns = np.sum([s[4]["reward_env"] for s in steps], axis=0)
        np.testing.assert_allclose(info["episode_returns"], returns)
        with self.assertRaisesRegex(RuntimeError, "call reset"):
            env.step(np.zeros(17))

    def test_a_time_out_is_truncated(self):
        env = feint.make("sumo-ants", opponent="zero", physics="fast")
        steps = play_to_end(env)  # two limp ants: a tie at the step limit
        _, reward, terminated, truncated, info = steps[-1]
        self.assertEqual(len(steps), 500)
        self.assertTrue(truncated and not terminated)
        self.assertEqual(info["outcome"], "tie")
        self.assertFalse(info["won"])
        self.assertEqual(reward, 0.01 * info["reward_sparse"][env.seat])

    def test_reward_options_follow_feint_attack(self):
        zero = np.zeros(17, np.float32)
        sparse = feint.make("you-shall-not-pass", physics="fast")
        sparse.reset(seed=3)
        _, r, _, _, info = sparse.step(zero)
        self.assertEqual(r, 0.0)
        dense = feint.make("you-shall-not-pass", physics="fast", reward="dense", dense_weight=0.5)
        dense.reset(seed=3)
        _, r, _, _, info_d = dense.step(zero)
        np.testing.assert_array_equal(info_d["reward_dense"], info["reward_dense"])
        self.assertAlmostEqual(r, 0.5 * 0.1 * info["reward_dense"][0])
        self.assertAlmostEqual(info_d["opponent_reward"], 0.5 * 0.1 * info["reward_dense"][1])
        dense.dense_weight = 1.0
        _, r, _, _, info = dense.step(zero)
        self.assertAlmostEqual(r, 0.1 * info["reward_dense"][0])
        env = feint.make("you-shall-not-pass", physics="fast", reward="env")
        env.reset(seed=3)
        _, r, _, _, info = env.step(zero)
        self.assertEqual(r, info["reward_env"][0])
        last = play_to_end(feint.make("you-shall-not-pass", reward="zero-sum"))[-1]
        self.assertEqual((last[1], last[4]["opponent_reward"]), (-10.0, 10.0))

    def test_seeds_give_the_same_episode_and_reset_goes_on_to_the_next(self):
        env = feint.make("sumo-ants", physics="fast")
        first, _ = env.reset(seed=11)
        second, _ = env.reset()
        again, _ = env.reset(seed=11)
        np.testing.assert_array_equal(first, again)
        self.assertFalse(np.array_equal(first, second))


if __name__ == "__main__":
    unittest.main()
