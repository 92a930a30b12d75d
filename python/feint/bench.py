"""Throughput of feint from Python, on one machine and one thread count:

1. ``feint.make_vec`` with uniformly random learner actions (drawn by numpy;
   the opponent a zoo policy, inside Rust), against ``feint bench``'s
   raw-physics rate of the same game, physics profile and threads with the same players (``--agentS random``
   for the learner's seat; the ratio's goal: >= 0.85), against the physics of
   its own steps (``timing()``), and against ``feint bench``'s zoo-vs-zoo
   physics (random actions make other states, at another cost per step);
   at each ``--num-envs`` size, in rounds that alternate with the reference
   (the machine's speed drifts), the median round's ratio the result;
2. ``gymnasium.vector.AsyncVectorEnv`` over ``feint.make`` (one process per game);
3. with Stable-Baselines3 installed, PPO end to end (collection and updates)
   through ``feint.sb3.make_vec``.

    .deps/venv/bin/python python/feint/bench.py --threads 2 --out docs/results/python-bench.json

Env steps are counted per game (num_envs games stepping once are num_envs env
steps). Nothing here is a test: run it on an otherwise idle machine.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np

import feint


def physics_only(feint_bin, game, physics, threads, steps, rounds, random_seat=None):
    """``feint bench``'s raw-physics env steps/s (best round) for the game: zoo
    against zoo, or with ``random_seat`` playing uniformly random actions."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "bench.json")
        cmd = [feint_bin, "bench", "--games", game, "--physics", physics, "--threads", str(threads)]
        cmd += ["--steps", str(steps), "--rounds", str(rounds), "--json", out]
        if random_seat is not None:
            cmd += [f"--agent{random_seat}", "random"]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            (row,) = json.load(f)
    return row["raw_physics"], row["with_zoo_policies"]


def uniform_actions(space, seed=0):
    """Uniformly random actions of a bounded ``Box`` space, drawn by numpy
    directly: Gymnasium's ``space.sample()`` costs 20-100 us a call, which is
    the benchmark's own cost, not the environment's."""
    rng = np.random.default_rng(seed)
    low, span = space.low, space.high - space.low
    return lambda: rng.random(low.shape, dtype=np.float32) * span + low


def rate(step, actions, seconds, after_warm_up=lambda: None):
    """Calls per second of ``step(actions())`` over about ``seconds`` (after a warm-up), and those seconds."""
    for _ in range(20):
        step(actions())
    after_warm_up()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step(actions())
        n += 1
    wall = time.perf_counter() - start
    return n / wall, wall


def bench_make_vec(game, num_envs, physics, threads, seconds):
    """make_vec's env steps/s, the physics-only rate of the same steps, and Rust's share of the wall time."""
    envs = feint.make_vec(game, num_envs, physics=physics, threads=threads)
    envs.reset(seed=0)
    before = {}
    calls, wall = rate(envs.step, uniform_actions(envs.action_space), seconds, lambda: before.update(envs.timing()))
    after = envs.timing()
    envs.close()
    steps = after["steps"] - before["steps"]
    game_seconds = (after["game_seconds"] - before["game_seconds"]) / after["threads"]
    return calls * num_envs, steps / game_seconds, (after["step_seconds"] - before["step_seconds"]) / wall


def bench_async(game, num_envs, physics, seconds):
    envs = gym.vector.AsyncVectorEnv([lambda: feint.make(game, physics=physics)] * num_envs)
    envs.reset(seed=0)
    calls, _ = rate(envs.step, uniform_actions(envs.action_space), seconds)
    envs.close()
    return calls * num_envs


def bench_sb3(game, num_envs, physics, threads, steps):
    try:
        from stable_baselines3 import PPO
    except ImportError:
        return None
    import torch

    import feint.sb3

    torch.set_num_threads(threads)
    envs = feint.sb3.make_vec(game, num_envs, physics=physics, threads=threads)
    model = PPO("MlpPolicy", envs, n_steps=max(2048 // num_envs, 64), batch_size=512, seed=0, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model.num_timesteps / (time.perf_counter() - start)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--game", default="you-shall-not-pass")
    p.add_argument("--physics", default="faithful")
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument(
        "--num-envs",
        default="16,32",
        help="games per vector env, comma-separated: make_vec is measured at each (its fixed cost per call weighs "
        "less with more games); AsyncVectorEnv and SB3 at the first",
    )
    p.add_argument("--seconds", type=float, default=10.0, help="length of each timed loop")
    p.add_argument("--rounds", type=int, default=3, help="rounds of the reference and make_vec, alternated")
    p.add_argument("--bench-steps", type=int, default=1500, help="feint bench --steps")
    p.add_argument("--bench-rounds", type=int, default=3, help="feint bench --rounds")
    p.add_argument("--sb3-steps", type=int, default=65536, help="PPO steps for the end-to-end rate (0: skip)")
    p.add_argument("--feint", default=os.environ.get("FEINT_BIN", "target/release/feint"), help="the feint CLI")
    p.add_argument("--out", help="write the numbers as JSON here")
    args = p.parse_args(argv)

    bench = (args.feint, args.game, args.physics, args.threads, args.bench_steps, args.bench_rounds)
    raw, with_zoo = physics_only(*bench)
    probe = feint.make_vec(args.game, 1, physics=args.physics, threads=1)
    seat = probe.seat
    probe.close()
    # The machine's speed drifts by several percent over minutes, so the
    # reference and make_vec alternate, and each round gives its own ratios.
    sizes = [int(n) for n in args.num_envs.split(",")]
    rounds = []
    for _ in range(args.rounds):
        raw_random, _ = physics_only(*bench, random_seat=seat)
        row = {"feint_bench_raw_physics_random_learner": raw_random, "make_vec": []}
        for n in sizes:
            vec, same_steps, rust_share = bench_make_vec(args.game, n, args.physics, args.threads, args.seconds)
            row["make_vec"].append(
                {
                    "num_envs": n,
                    "random_actions": vec,
                    "over_raw_physics_random_learner": vec / raw_random,
                    "physics_only_of_its_steps": same_steps,
                    "over_its_steps_physics": vec / same_steps,
                    "rust_share_of_wall": rust_share,
                }
            )
        rounds.append(row)
    median = {
        n: statistics.median(r["make_vec"][i]["over_raw_physics_random_learner"] for r in rounds)
        for i, n in enumerate(sizes)
    }
    asynchronous = bench_async(args.game, sizes[0], args.physics, args.seconds)
    sb3 = bench_sb3(args.game, sizes[0], args.physics, args.threads, args.sb3_steps) if args.sb3_steps else None
    first = statistics.median(r["make_vec"][0]["random_actions"] for r in rounds)
    result = {
        "game": args.game,
        "physics": args.physics,
        "threads": args.threads,
        "cpus": os.cpu_count(),
        "learner_seat": seat,
        "feint_bench_raw_physics": raw,
        "feint_bench_with_zoo_policies": with_zoo,
        "rounds": rounds,
        "median_make_vec_over_raw_physics_random_learner": {str(n): v for n, v in median.items()},
        "async_num_envs": sizes[0],
        "async_vector_env_over_make": asynchronous,
        "make_vec_over_async": first / asynchronous,
        "sb3_ppo_end_to_end": sb3,
    }
    print(json.dumps(result, indent=2))
    if args.out:
        tmp = args.out + ".partial"
        with open(tmp, "w") as f:
            json.dump(result, f, indent=2)
            f.write("\n")
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
