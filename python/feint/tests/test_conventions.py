"""What Gymnasium, PettingZoo and SB3 users expect: registered ids with an
EnvSpec, gymnasium.make_vec, metadata, repr, PettingZoo's AEC constructors,
spaces dicts, max_cycles and state, typed signatures, feint.__version__, and
arguments out of range as ValueErrors naming them."""

import functools
import inspect
import types
import unittest
import warnings

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test
from pettingzoo.utils.env import AECEnv

import feint

GAME = "you-shall-not-pass"


class Registration(unittest.TestCase):
    def test_every_game_has_an_id_with_a_spec(self):
        self.assertEqual(sorted(feint.ENV_IDS), sorted(feint.games()))
        self.assertEqual(feint.ENV_IDS[GAME], "feint/YouShallNotPass-v0")
        for game, env_id in feint.ENV_IDS.items():
            with self.subTest(env_id=env_id):
                spec = gym.spec(env_id)
                self.assertEqual(spec.max_episode_steps, 500)
                self.assertEqual(spec.kwargs, {"game": game})

    def test_gymnasium_make_passes_check_env_and_takes_makes_arguments(self):
        for env_id in ("feint/YouShallNotPass-v0", "feint/SumoAnts-v0"):
            with self.subTest(env_id=env_id), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # unbounded observations
                env = gym.make(env_id, opponent="zoo:1", physics="fast")
                self.assertIsInstance(env, gym.wrappers.TimeLimit)
                check_env(env.unwrapped)
                env.close()
        env = gym.make("feint/SumoAnts-v0", opponent="zero", physics="fast", seat=0)
        self.assertEqual(env.unwrapped.seat, 0)
        env.reset(seed=0)
        for steps in range(1, 501):
            *_, terminated, truncated, info = env.step(np.zeros(8, np.float32))
            if terminated or truncated:
                break
        self.assertEqual((steps, truncated, info["outcome"]), (500, True, "tie"))  # TimeLimit and the game agree

    def test_gymnasium_make_vec_is_feints_vector_env(self):
        envs = gym.make_vec("feint/SumoAnts-v0", num_envs=3, physics="fast", threads=1)
        self.assertIsInstance(envs, feint.FeintVecEnv)
        self.assertEqual(envs.num_envs, 3)
        obs, _ = envs.reset(seed=4)
        np.testing.assert_array_equal(obs[2], feint.make("sumo-ants", physics="fast").reset(seed=6)[0])
        with self.assertRaisesRegex(ValueError, "max_episode_steps 100"):
            gym.make_vec("feint/SumoAnts-v0", num_envs=2, max_episode_steps=100)
        sync = gym.make_vec("feint/SumoAnts-v0", num_envs=2, vectorization_mode="sync", physics="fast")
        self.assertEqual(sync.reset(seed=4)[0].shape, (2, 137))

    def test_render_fps_is_the_games_and_the_classes(self):
        for view in (feint.make(GAME), feint.make_vec(GAME, 1), feint.parallel_env(GAME)):
            with self.subTest(view=type(view).__name__):
                self.assertEqual(view.metadata["render_fps"], round(1 / view.game_spec["dt"]))
                self.assertEqual(type(view).metadata["render_fps"], view.metadata["render_fps"])
        self.assertEqual(gym.make("feint/KickAndDefend-v0").metadata["render_fps"], 67)

    def test_autoreset_mode_is_the_one_the_games_run(self):
        self.assertEqual(feint.make_vec(GAME, 1).metadata["autoreset_mode"], AutoresetMode.NEXT_STEP)
        same = feint.make_vec(GAME, 1, physics="fast", autoreset=AutoresetMode.SAME_STEP)
        self.assertEqual(same.metadata["autoreset_mode"], AutoresetMode.SAME_STEP)
        self.assertEqual(feint.FeintVecEnv.metadata["autoreset_mode"], AutoresetMode.NEXT_STEP)  # the class's default
        # Same-step: the episode that ends hands its last observation and end keys over in info.
        same = feint.make_vec("sumo-ants", 2, physics="fast", opponent="zero", autoreset="same-step", threads=1)
        single = feint.make("sumo-ants", physics="fast", opponent="zero")
        same.reset(seed=[3, 3])
        single.reset(seed=3)
        for _ in range(500):
            obs, _, _, truncated, info = same.step(np.zeros((2, 8)))
            last, *_, single_info = single.step(np.zeros(8))
        self.assertTrue(truncated.all())
        np.testing.assert_array_equal(info["final_obs"][1], last)
        self.assertEqual(list(info["final_info"]["outcome"]), ["tie", "tie"])
        self.assertTrue(info["_final_info"].all())
        np.testing.assert_array_equal(obs[0], single.reset()[0])  # already the next episode
        with self.assertRaisesRegex(ValueError, "autoreset"):
            feint.make_vec(GAME, 1, autoreset=AutoresetMode.DISABLED)

    def test_repr_says_what_the_env_is(self):
        self.assertEqual(
            repr(feint.make(GAME, physics="fast")),
            "FeintEnv('you-shall-not-pass', physics='fast', reward='sparse', seat=0 (blocker), opponent='zoo:1')",
        )
        self.assertEqual(
            repr(feint.make_vec("sumo-ants", 4, threads=2, reward="dense")),
            "FeintVecEnv('sumo-ants', physics='faithful', reward='dense', num_envs=4, seat=1 (agent1), "
            "opponent='zoo:1', threads=2, autoreset_mode=NextStep)",
        )
        par = feint.parallel_env("kick-and-defend", max_cycles=10)
        self.assertEqual(
            repr(par),
            "FeintParallelEnv('kick-and-defend', physics='faithful', reward='sparse', agents=['kicker', 'keeper'], "
            "max_cycles=10)",
        )
        par.close()
        self.assertTrue(repr(par).endswith(", closed)"))


class PettingZoo(unittest.TestCase):
    def test_aec_constructors_pass_api_test(self):
        for make in (feint.env, feint.raw_env):
            with self.subTest(make=make.__name__):
                aec = make("sumo-ants", physics="fast")
                self.assertIsInstance(aec, AECEnv)
                self.assertEqual(aec.possible_agents, ["agent0", "agent1"])
                api_test(aec, num_cycles=300)

    def test_spaces_dicts_state_and_max_cycles(self):
        par = feint.parallel_env(GAME, physics="fast")
        self.assertEqual(par.observation_spaces["runner"], par.observation_space("runner"))
        self.assertEqual(par.action_spaces["blocker"].shape, (17,))
        self.assertEqual(par.state_space.shape, (760,))
        obs, _ = par.reset(seed=1)
        np.testing.assert_array_equal(par.state(), np.concatenate([obs["blocker"], obs["runner"]]))
        obs, *_ = par.step({a: np.zeros(17) for a in par.agents})
        np.testing.assert_array_equal(par.state(), np.concatenate([obs["blocker"], obs["runner"]]))
        self.assertIn(par.state(), par.state_space)
        mod = types.SimpleNamespace(
            parallel_env=functools.partial(feint.parallel_env, "sumo-ants", physics="fast"),
            env=functools.partial(feint.env, "sumo-ants", physics="fast"),
        )
        max_cycles_test(mod)
        short = feint.parallel_env("sumo-ants", physics="fast", max_cycles=3)
        short.reset(seed=0)
        for _ in range(3):
            _, _, terminated, truncated, _ = short.step({a: np.zeros(8) for a in short.agents})
        self.assertEqual((terminated, truncated, short.agents), ({"agent0": False, "agent1": False}, {"agent0": True, "agent1": True}, []))
        self.assertEqual(len(short.reset()[0]), 2)  # the next episode
        parallel_api_test(feint.parallel_env("sumo-ants", physics="fast", max_cycles=20), num_cycles=100)
        for bad in (0, 501, 2.5):
            with self.subTest(max_cycles=bad), self.assertRaisesRegex(ValueError, "max_cycles .* from 1 to 500"):
                feint.parallel_env(GAME, max_cycles=bad)

    def test_unknown_agents_are_refused(self):
        par = feint.parallel_env(GAME, physics="fast")
        par.reset(seed=0)
        actions = {"blocker": np.zeros(17), "runner": np.zeros(17), "goalie": np.zeros(17)}
        with self.assertRaisesRegex(ValueError, "'goalie', which is not an agent of this game; the agents are blocker"):
            par.step(actions)
        with self.assertRaisesRegex(ValueError, "'goalie' is not an agent"):
            par.action_space("goalie")

    def test_human_rendering_without_a_display_is_a_clear_error(self):
        import os
        from unittest import mock

        with mock.patch.dict(os.environ, {"DISPLAY": ""}):
            with self.assertRaisesRegex(RuntimeError, r'render_mode="human" needs a display.*\n  fix: .*xvfb-run'):
                feint.parallel_env(GAME, render_mode="human")
        with self.assertRaisesRegex(ValueError, "unknown render_mode 'human'; this environment renders rgb_array"):
            feint.make(GAME, render_mode="human")  # Gymnasium's views draw frames only


class Typing(unittest.TestCase):
    def test_the_constructors_have_explicit_typed_parameters(self):
        for fn in (feint.make, feint.make_vec, feint.parallel_env, feint.player):
            with self.subTest(fn=fn.__name__):
                params = inspect.signature(fn).parameters.values()
                self.assertFalse([p for p in params if p.kind is p.VAR_KEYWORD], "no **kwargs")
                self.assertTrue(all(p.annotation is not p.empty for p in params), "every parameter annotated")
                self.assertIsNot(inspect.signature(fn).return_annotation, inspect.Signature.empty)
        self.assertIn("dense_weight", inspect.signature(feint.make).parameters)
        self.assertIn("threads", inspect.signature(feint.make_vec).parameters)
        self.assertIn("max_cycles", inspect.signature(feint.parallel_env).parameters)

    def test_version_and_py_typed(self):
        import importlib.metadata
        import pathlib

        self.assertRegex(feint.__version__, r"^\d+\.\d+\.\d+")
        self.assertEqual(feint.__version__, importlib.metadata.version("feint"))
        self.assertTrue((pathlib.Path(feint.__file__).parent / "py.typed").is_file())


class ArgumentErrors(unittest.TestCase):
    def test_out_of_range_arguments_are_value_errors_naming_them(self):
        env = feint.make(GAME, physics="fast")
        envs = feint.make_vec(GAME, 2, physics="fast", threads=1)
        par = feint.parallel_env(GAME, physics="fast")
        cases = [
            (lambda: env.reset(seed=2**64), r"seed 18446744073709551616 is not a seed: .* 0 to 2\*\*64 - 1"),
            (lambda: env.reset(seed=-1), r"seed -1 is not a seed"),
            (lambda: env.reset(seed=1.5), r"seed 1.5 is not a seed"),
            (lambda: envs.reset(seed=2**64 - 1), r"seed 18446744073709551615: .* from 0 to 2\*\*64 - 2"),
            (lambda: envs.reset(seed=[0, 2**64]), r"seed\[1\] 18446744073709551616 is not a seed"),
            (lambda: par.reset(seed=2**64), "seed 18446744073709551616 is not a seed"),
            (lambda: feint.player("zoo:1", GAME, 1, seed=2**64), "seed 18446744073709551616 is not a seed"),
            (lambda: feint.player("zoo:1", GAME, 1).reset(seed=-5), "seed -5 is not a seed"),
            (lambda: feint.make_vec(GAME, 2, threads=-1), r"threads -1 must be a whole number from 1 to 4096"),
            (lambda: feint.make_vec(GAME, 2, threads=0), r"threads 0 must be"),
            (lambda: feint.make_vec(GAME, 2, threads=2**70), r"threads 1180591620717411303424 must be"),
            (lambda: feint.make_vec(GAME, -3), r"num_envs -3 must be a whole number from 1 to"),
            (lambda: feint.make_vec(GAME, 2**80), r"num_envs 1208925819614629174706176 must be a whole number"),
            (lambda: feint.make_vec(GAME, 10**8), r"num_envs 100000000 is more games than fit in memory: 1 to \d+ here"),
            (lambda: feint.make(GAME, mask_seat=-1), "mask_seat -1 is not a seat number"),
            (lambda: feint.make(GAME, seat=-1), "seat -1 does not exist|not a seat number"),
            (lambda: feint.make(GAME, render_size=(0, 10)), "render_size width 0 must be a whole number from 1"),
            (lambda: feint.make(GAME, render_size=640), r"render_size 640 must be \(width, height\)"),
        ]
        for call, message in cases:
            with self.subTest(message=message), self.assertRaisesRegex(ValueError, message):
                call()
        env.reset(seed=2**64 - 1)  # the ends of the range are seeds
        envs.reset(seed=2**64 - 2)


if __name__ == "__main__":
    unittest.main()
