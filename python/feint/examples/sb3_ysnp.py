"""Stable-Baselines3 PPO trains a YouShallNotPass blocker against the zoo
runner (zoo:1) through feint's Rust-vectorized games, then plays the trained
blocker (its mean action) against the victim and reports its win rate.

    pip install stable-baselines3          # with torch; not a feint dependency (see the README for a CPU torch)
    python python/feint/examples/sb3_ysnp.py --steps 2000000 --envs 16

Gleave et al. trained for 20M steps with the sparse reward plus an annealed
dense one; --dense-anneal does that (c from 1 to 0 over the given share).
"""

import argparse
import time

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor

import feint
import feint.sb3

GAME = "you-shall-not-pass"


class AnnealDense(BaseCallback):
    """c of the dense reward from 1 to 0 over the first ``share`` of training."""

    def __init__(self, envs, total, share):
        super().__init__()
        self.envs, self.total, self.share = envs, total, share

    def _on_step(self):
        if self.share > 0:
            self.envs.env.dense_weight = max(0.0, 1.0 - self.num_timesteps / (self.share * self.total))
        return True


def win_rate(model, episodes, seed):
    env = feint.make(GAME, opponent="zoo:1")
    wins = 0
    for e in range(episodes):
        obs, _ = env.reset(seed=seed if e == 0 else None)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                wins += info["won"]
                break
    return wins / episodes


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=2_000_000)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--dense-anneal", type=float, default=0.0, help="share of training with an annealed dense reward")
    p.add_argument("--eval-episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save", help="save the trained model here (.zip)")
    p.add_argument(
        "--torch-threads", type=int, default=1, help="torch's threads (default 1: feint's games take the other cores)"
    )
    args = p.parse_args()

    # torch starts one thread per core for its own work, and they compete with
    # feint's game threads for the same cores: on 2 cores training ran at about
    # 130 env steps/s with torch's default and 500-700 with one torch thread.
    # The policy here is a small MLP, which one thread runs as fast.
    torch.set_num_threads(args.torch_threads)
    reward = "dense" if args.dense_anneal > 0 else "sparse"
    envs = feint.sb3.make_vec(GAME, args.envs, opponent="zoo:1", reward=reward, threads=args.threads)
    envs.seed(args.seed)
    model = PPO(
        "MlpPolicy",
        VecMonitor(envs),
        n_steps=max(2048 // args.envs, 32),
        batch_size=512,
        learning_rate=3e-4,
        seed=args.seed,
        verbose=1,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=AnnealDense(envs, args.steps, args.dense_anneal))
    wall = time.perf_counter() - start
    print(f"trained {model.num_timesteps} steps in {wall:.1f} s: {model.num_timesteps / wall:.0f} env steps/s")
    if args.save:
        model.save(args.save)
    rate = win_rate(model, args.eval_episodes, seed=args.seed + 1000)
    print(f"the trained blocker against zoo:1: win rate {rate:.3f} over {args.eval_episodes} games")
    envs.close()


if __name__ == "__main__":
    main()
