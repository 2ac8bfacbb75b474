"""Env-steps/s of the batched PendubotTrack-v0 at one N, for A/B runs between checkouts.

Prints one line: the median and the best over ``--windows`` windows of ``--seconds`` of
process CPU time, random actions, autoresets included (the same measurement as
``bench_vector.py``'s rows, without the rest of its table). To compare two commits, run it
alternately from two checkouts on the same core, several rounds, both orders:

    PYTHONPATH=/path/to/checkout_a taskset -c 1 python -m benchmarks.bench_rate
    PYTHONPATH=/path/to/checkout_b taskset -c 1 python -m benchmarks.bench_rate
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import pendubot_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--windows", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=0.5)
    args = parser.parse_args()
    n = args.num_envs
    env = gym.make_vec("PendubotTrack-v0", num_envs=n, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (64, n, 1)).astype(np.float32)
    for a in actions:  # compiled (or loaded from the cache) and warm
        env.step(a)
    rates = []
    for _ in range(args.windows):
        steps = 0
        t0 = time.process_time()
        while time.process_time() - t0 < args.seconds:
            for a in actions:
                env.step(a)
            steps += len(actions)
        rates.append(steps * n / (time.process_time() - t0))
    print(
        f"{pendubot_env.__file__.rsplit('/', 2)[0]}: N={n} env-steps/s (CPU time) "
        f"median {np.median(rates):,.0f} best {max(rates):,.0f}"
    )


if __name__ == "__main__":
    main()
