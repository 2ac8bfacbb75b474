"""A long run of ``PendubotTrack-v0`` with random actions: memory drift and non-finite values.

Steps the env ``--steps`` times (default 1e6) with seeded uniform random actions in
[-1.5, 1.5] (a third of them outside the action range, so clipping is exercised), resetting
whenever an episode ends (random torques make the arm fall within a second, so this also runs
tens of thousands of resets). Every ``--every`` steps it records the resident set size
(``/proc/self/statm``), the Python heap in use (``tracemalloc`` is off: it would slow the
loop; ``gc`` object counts instead) and the counts of non-finite observations and rewards and
of observations outside the observation space. Prints a table; exits with status 1 if any
value was non-finite or outside the space (the numbers, not a timing, are the result).

``--wrapped`` runs the same loop through the full perturbation stack of
:mod:`pendubot_env.wrappers` (noise, pulses, torque noise, lag, delay, domain randomisation,
reference variation).

Usage::

    taskset -c 1 python -m benchmarks.bench_memory                 # 1e6 steps, bare env
    taskset -c 1 python -m benchmarks.bench_memory --wrapped --steps 200000
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
import time

import numpy as np

from pendubot_env import PendubotTrackEnv
from pendubot_env.wrappers import (
    ActuatorLag,
    DomainRandomization,
    InputDelay,
    ObservationNoise,
    ReferenceVariation,
    TorqueNoise,
    TorquePulses,
)

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 2**20


def make_env(wrapped: bool):
    env = PendubotTrackEnv()
    if not wrapped:
        return env
    env = ReferenceVariation(env, alpha=(0.1, 1.0), amplitude=(0.3, 1.4), phase=(0, 2 * math.pi))
    env = DomainRandomization(env, {"m2": (0.5, 1.5), "I1": (0.5, 1.5)}, {"mu1": (0, 0.05)})
    env = ObservationNoise(env, [0.01, 0.01, 0.1, 0.1, 0.0, 0.0])
    env = TorquePulses(env, rate=1.0, amplitude=(0.5, 4.0))
    env = TorqueNoise(env, 0.5)
    env = ActuatorLag(env, 0.02)
    return InputDelay(env, 2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--every", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--wrapped", action="store_true")
    args = parser.parse_args(argv)

    env = make_env(args.wrapped)
    space = env.observation_space
    rng = np.random.default_rng(args.seed)
    env.reset(seed=args.seed)
    actions = rng.uniform(-1.5, 1.5, size=(args.every, 1)).astype(np.float32)
    bad_obs = bad_rew = outside = episodes = 0
    reasons: dict[str, int] = {}
    rows = [(0, rss_mib(), len(gc.get_objects()), 0, 0, 0, 0, 0.0)]
    t0 = time.perf_counter()
    for k in range(1, args.steps + 1):
        obs, reward, terminated, truncated, info = env.step(actions[k % args.every])
        if not np.all(np.isfinite(obs)):
            bad_obs += 1
        if not math.isfinite(float(reward)):
            bad_rew += 1
        if not space.contains(obs):
            outside += 1
        if terminated or truncated:
            reason = info["termination_reason"] or "truncated"
            reasons[reason] = reasons.get(reason, 0) + 1
            episodes += 1
            env.reset()
        if k % args.every == 0:
            actions = rng.uniform(-1.5, 1.5, size=(args.every, 1)).astype(np.float32)
            gc.collect()
            rows.append(
                (k, rss_mib(), len(gc.get_objects()), bad_obs, bad_rew, outside, episodes,
                 time.perf_counter() - t0)
            )  # fmt: skip

    label = "wrapped stack" if args.wrapped else "bare env"
    print(f"PendubotTrack-v0, {label}: {args.steps} random-action steps, seed {args.seed}")
    print()
    print(
        "| steps | RSS (MiB) | gc objects | non-finite obs | non-finite reward "
        "| obs outside space | episodes | wall (s) |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.1f} | {r[2]} | {r[3]} | {r[4]} | {r[5]} | {r[6]} | {r[7]:.1f} |")
    first, last = rows[1] if len(rows) > 1 else rows[0], rows[-1]
    print()
    print(
        f"RSS drift after the first {first[0]} steps: {last[1] - first[1]:+.2f} MiB; "
        f"gc objects {last[2] - first[2]:+d}; episode ends: "
        + ", ".join(f"{k} {v}" for k, v in sorted(reasons.items()))
    )
    return 1 if (bad_obs or bad_rew or outside) else 0


if __name__ == "__main__":
    sys.exit(main())
