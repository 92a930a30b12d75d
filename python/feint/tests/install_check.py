"""What a user gets from one ``pip install ./python/feint`` in a fresh virtual
environment, checked from inside it (``test_install.py`` makes the
environment and runs this with its Python): ``import feint``, a registered
Gymnasium id through ``check_env``, ``gymnasium.make_vec``, PettingZoo's
``api_test``, ``parallel_api_test`` and (with ``--render``, under a display)
``render_test``, and the ``feint`` command beside this Python. Prints one
line per check; any failure raises."""

import functools
import os
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test

import feint


def main():
    print(f"feint {feint.__version__} from {os.path.dirname(feint.__file__)}")
    assert "site-packages" in feint.__file__, "feint is imported from the install, not the checkout"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded observations
        env = gym.make("feint/YouShallNotPass-v0", physics="fast")
        check_env(env.unwrapped)
    print(f"check_env: {env}")
    envs = gym.make_vec("feint/SumoAnts-v0", num_envs=4, physics="fast", threads=1)
    obs, _ = envs.reset(seed=0)
    for _ in range(20):
        obs, *_ = envs.step(np.zeros((4, 8), np.float32))
    print(f"gymnasium.make_vec: {envs!r}, obs {obs.shape}")
    api_test(feint.env("sumo-ants", physics="fast"), num_cycles=100)
    print("pettingzoo api_test: passed")
    parallel_api_test(feint.parallel_env("sumo-ants", physics="fast"), num_cycles=100)
    print("pettingzoo parallel_api_test: passed")
    if "--render" in sys.argv:
        from pettingzoo.test import render_test

        render_test(functools.partial(feint.env, "sumo-ants", physics="fast", render_size=(160, 120)))
        print(f"pettingzoo render_test: passed (human and rgb_array, DISPLAY={os.environ.get('DISPLAY')})")
    command = os.path.join(os.path.dirname(sys.executable), "feint")
    for args in (["--version"], ["assets", "where"], ["assets", "verify"]):
        out = subprocess.run([command, *args], capture_output=True, text=True, check=True)
        print(f"feint {' '.join(args)}: {out.stdout.strip().splitlines()[-1]}")


if __name__ == "__main__":
    main()
