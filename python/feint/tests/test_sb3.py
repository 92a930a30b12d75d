"""feint.sb3: the documented Stable-Baselines3 path. SB3 brings torch, which
the test environment does not install (CI stays without it): these tests run
where SB3 is installed (pip install stable-baselines3) and skip elsewhere,
CI included."""

import importlib.util
import unittest

import numpy as np

import feint

HAVE_SB3 = importlib.util.find_spec("stable_baselines3") is not None
GAME = "you-shall-not-pass"


class WithoutSB3(unittest.TestCase):
    def test_import_feint_does_not_import_sb3_or_torch(self):
        import subprocess
        import sys

        code = "import sys, feint; print('stable_baselines3' in sys.modules, 'torch' in sys.modules)"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        self.assertEqual(out.stdout.split(), ["False", "False"])


@unittest.skipUnless(HAVE_SB3, "Stable-Baselines3 is not installed (pip install stable-baselines3; not in CI)")
class SB3(unittest.TestCase):
    def test_triton_after_a_rendered_frame_does_not_crash(self):
        # PyPI's torch brings triton, whose own LLVM crashes the process when it is
        # first imported after Mesa's; feint imports it before its first frame.
        import subprocess
        import sys

        code = (
            "import feint; e = feint.make('sumo-ants', physics='fast', render_mode='rgb_array', render_size=(32, 24)); "
            "e.reset(seed=0); e.render(); import torch; torch.optim.Adam([torch.zeros(1, requires_grad=True)])"
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        self.assertEqual(out.returncode, 0, out.stderr[-2000:])

    def test_ppo_takes_the_documented_path_and_the_checker_passes(self):
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_checker import check_env

        torch.set_num_threads(1)
        envs = feint.sb3.make_vec(GAME, 2, physics="fast", threads=1)
        model = PPO("MlpPolicy", envs, n_steps=64, batch_size=64, n_epochs=1, seed=0)
        model.learn(total_timesteps=128)
        self.assertEqual(model.num_timesteps, 128)
        with self.assertRaisesRegex(ValueError, "fix: make them with feint.sb3.make_vec"):
            feint.sb3.wrap(feint.make_vec(GAME, 2))
        check_env(feint.make(GAME, physics="fast"))

    def test_attributes_and_methods_respect_indices(self):
        envs = feint.sb3.make_vec("sumo-ants", 3, physics="fast", threads=1, reward="dense", render_mode="rgb_array")
        self.assertEqual(envs.get_attr("seat"), [1, 1, 1])
        self.assertEqual([g.index for g in envs._games], [0, 1, 2])
        self.assertEqual(len(envs.get_attr("game_spec", indices=[0, 2])), 2)
        self.assertEqual(envs.get_attr("seat", indices=1), [1])
        with self.assertRaisesRegex(IndexError, "indices: 3 is not a game"):
            envs.get_attr("seat", indices=[3])
        envs.set_attr("dense_weight", 0.25)
        self.assertEqual(envs.get_attr("dense_weight", indices=[2]), [0.25])
        with self.assertRaisesRegex(ValueError, "shared by all 3 games"):
            envs.set_attr("dense_weight", 0.5, indices=[0])
        with self.assertRaisesRegex(AttributeError, "cannot be set"):
            envs.set_attr("seat", 0)
        envs.reset()
        for _ in range(5):
            envs.step(np.random.default_rng(0).uniform(-1, 1, (3, 8)))
        frames = envs.env_method("render", indices=[1, 2])
        self.assertEqual(len(frames), 2)
        np.testing.assert_array_equal(frames[0], envs.env._frame(1))
        self.assertFalse(np.array_equal(frames[0], frames[1]), "each index renders its own game")


if __name__ == "__main__":
    unittest.main()
