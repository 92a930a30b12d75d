"""render_mode="rgb_array": frames from feint's headless renderer (EGL), for
Gymnasium's RecordVideo. Skipped without EGL unless FEINT_REQUIRE_RENDER=1
(./x test sets it where EGL is installed)."""

import ctypes.util
import functools
import os
import threading
import unittest

import numpy as np

import feint
from common import Xvfb

HAVE_EGL = ctypes.util.find_library("EGL") is not None
REQUIRED = os.environ.get("FEINT_REQUIRE_RENDER") == "1"


@unittest.skipUnless(HAVE_EGL or REQUIRED, "no libEGL here (apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)")
class Render(unittest.TestCase):
    def test_a_frame_shows_the_game_and_follows_it(self):
        env = feint.make("sumo-ants", render_mode="rgb_array", render_size=(160, 120), physics="fast")
        env.reset(seed=0)
        first = env.render()
        self.assertEqual((first.shape, first.dtype), ((120, 160, 3), np.uint8))
        self.assertGreater(first.std(), 10, "the frame shows something")
        for _ in range(20):
            env.step(env.action_space.sample())
        self.assertFalse(np.array_equal(env.render(), first), "the agents moved")
        # Another game (another scene) and back: the renderer is remade each time.
        other = feint.make("you-shall-not-pass", render_mode="rgb_array", render_size=(160, 120))
        other.reset(seed=0)
        self.assertEqual(other.render().shape, (120, 160, 3))
        self.assertEqual(env.render().shape, (120, 160, 3))
        envs = feint.make_vec("sumo-ants", 2, render_mode="rgb_array", render_size=(64, 48))
        envs.reset(seed=0)
        self.assertEqual([f.shape for f in envs.render()], [(48, 64, 3)] * 2)

    def test_a_renderer_alive_on_another_thread_is_an_error_not_a_wait(self):
        env = feint.make("sumo-ants", render_mode="rgb_array", render_size=(64, 48))
        env.reset(seed=0)
        env.render()  # this thread now holds the process's renderer
        errors = []
        t = threading.Thread(target=lambda: errors.append(self._render_catching(env)))
        t.start()
        t.join(timeout=60)
        self.assertFalse(t.is_alive(), "render hung")
        self.assertRegex(str(errors[0]), "another renderer is drawing")

    def test_gymnasiums_record_video_films_an_episode(self):
        import tempfile

        from gymnasium.wrappers import RecordVideo

        with tempfile.TemporaryDirectory() as out:
            env = feint.make("you-shall-not-pass", opponent="zoo:1", render_mode="rgb_array", render_size=(160, 120))
            env = RecordVideo(env, out, episode_trigger=lambda e: True, name_prefix="ysnp")
            env.reset(seed=0)
            done, steps = False, 0
            while not done:
                _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
                done, steps = terminated or truncated, steps + 1
            env.close()
            (video,) = os.listdir(out)
            self.assertEqual(video, "ysnp-episode-0.mp4")
            # The frames are in the file: a few kB each.
            self.assertGreater(os.path.getsize(os.path.join(out, video)), 20 * steps)

    def test_pettingzoos_render_test_passes_under_a_virtual_display(self):
        from pettingzoo.test import render_test

        with Xvfb():
            render_test(functools.partial(feint.env, "sumo-ants", physics="fast", render_size=(160, 120)))
            par = feint.parallel_env("you-shall-not-pass", render_mode="human", render_size=(64, 48))
            par.reset(seed=0)
            self.assertIsNone(par.render())  # shown in the window
            par.close()

    @staticmethod
    def _render_catching(env):
        try:
            env.render()
        except RuntimeError as e:
            return e
        return None


if __name__ == "__main__":
    unittest.main()
