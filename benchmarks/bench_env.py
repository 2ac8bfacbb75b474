"""Steps per second of PendubotTrack-v0 next to Gymnasium's Acrobot-v1, in one run.

Both are made with ``gym.make`` (so both carry the default wrappers), driven with
pre-generated random actions, and reset whenever an episode ends (resets are included in
the timing). Prints a table with steps/s for each and the ratio.

    python -m benchmarks.bench_env [--steps 200000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import pendubot_env  # noqa: F401  (registers PendubotTrack-v0)


def steps_per_second(env_id: str, actions: list, seed: int) -> tuple[float, int]:
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.step(actions[0])  # first step runs the passive checker and any JIT dispatch
    env.reset(seed=seed)
    episodes = 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
            episodes += 1
    elapsed = time.perf_counter() - t0
    env.close()
    return len(actions) / elapsed, episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3, help="best of N runs")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    pend_actions = list(rng.uniform(-1.0, 1.0, size=(args.steps, 1)).astype(np.float32))
    acro_actions = [int(a) for a in rng.integers(0, 3, size=args.steps)]

    rows = []
    for env_id, actions in (("PendubotTrack-v0", pend_actions), ("Acrobot-v1", acro_actions)):
        best, eps = 0.0, 0
        for r in range(args.repeats):
            sps, eps = steps_per_second(env_id, actions, seed=r)
            best = max(best, sps)
        rows.append((env_id, best, eps))
    ratio = rows[0][1] / rows[1][1]
    print(f"{'env':<20}{'steps/s (best of ' + str(args.repeats) + ')':>26}{'episodes':>10}")
    for env_id, sps, eps in rows:
        print(f"{env_id:<20}{sps:>26,.0f}{eps:>10}")
    print(f"ratio PendubotTrack-v0 / Acrobot-v1: {ratio:.2f}x  (target >= 4x)")


if __name__ == "__main__":
    main()
