"""The expert in closed loop: single-env steps/s through ``predict``, and the default suite.

1. The super-twisting expert (computed manifold, the paper's gains) drives
   ``PendubotTrack-v0`` (``gym.make(...).unwrapped``) through SB3's ``predict``, one
   observation per call, ``predict`` + ``step`` per control period, with the explicit and
   the implicit discretisation; Acrobot-v1 (unwrapped, random actions) is measured in the
   same process, window by window in turn, and the ratio is printed. Resets are in the
   timing.
2. The wall time of ``agents.evaluation.evaluate.run_suite("expert", default_suite())``: the default
   suite's 89 episodes of 2000 steps through the batched closed loop, metrics included.

Rates are medians over the windows, by wall clock and by process CPU time. To measure
another checkout with this script (the one before a change, say): ``cd /tmp &&
PYTHONPATH=OLD:NEW python -m benchmarks.bench_expert``, OLD's packages first. Pin it to one
core::

    taskset -c 0 python -m benchmarks.bench_expert [--steps 20000] [--windows 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pendubot_env  # noqa: F401  (registers the ids)

try:
    from agents.evaluation.evaluate import run_suite
    from agents.evaluation.suite import default_suite
except ImportError:  # a checkout from before the wings of agents/, measured for comparison
    from agents.evaluate import run_suite  # type: ignore[import-not-found, no-redef]
    from agents.suite import default_suite  # type: ignore[import-not-found, no-redef]
from benchmarks.provenance import provenance, write_results
from controllers.policy import SuperTwistingExpert

LAWS = ("explicit", "implicit")


def expert_window(env: Any, expert: SuperTwistingExpert, steps: int) -> tuple[float, float]:
    """Wall and CPU seconds of ``steps`` periods of ``predict`` + ``step``."""
    obs, _ = env.reset(seed=0)
    state = None
    start, running = np.ones(1, dtype=bool), np.zeros(1, dtype=bool)
    episode_start = start
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        action, state = expert.predict(obs, state, episode_start)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
            episode_start = start
        else:
            episode_start = running
    return time.perf_counter() - t0, time.process_time() - c0


def acrobot_window(env: Any, actions: list[int]) -> tuple[float, float]:
    """Wall and CPU seconds of the random-action steps (with their resets)."""
    env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - t0, time.process_time() - c0


def closed_loop_rates(steps: int, windows: int) -> dict[str, tuple[float, float]]:
    """Median steps/s (wall, CPU): the expert per law, and Acrobot-v1."""
    with warnings.catch_warnings():  # v0 is "out of date": its dynamics are v2's
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make("PendubotTrack-v0").unwrapped
    experts = {
        law: SuperTwistingExpert(
            manifold="computed", dt=env.dt, tau_max=env.tau_max, discretisation=law
        )
        for law in LAWS
    }
    acro = gym.make("Acrobot-v1").unwrapped
    actions = [int(a) for a in np.random.default_rng(0).integers(0, 3, steps)]
    jobs = {f"expert ({law}) + PendubotTrack-v0": (expert_window, env, e) for law, e in
            experts.items()}  # fmt: skip
    for e in experts.values():  # warm up
        expert_window(env, e, 500)
    acrobot_window(acro, actions[:500])
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in jobs}
    times["Acrobot-v1 (random actions)"] = []
    for _ in range(windows):
        for name, (fn, e_env, expert) in jobs.items():
            times[name].append(fn(e_env, expert, steps))
        times["Acrobot-v1 (random actions)"].append(acrobot_window(acro, actions))
    env.close()
    acro.close()
    return {
        name: (
            steps / statistics.median(t[0] for t in ts),
            steps / statistics.median(t[1] for t in ts),
        )
        for name, ts in times.items()
    }


def suite_times(repeats: int) -> tuple[float, float, int]:
    """Median wall and CPU seconds of the expert on the default suite, and its episodes."""
    suite = default_suite()
    run_suite("expert", suite)  # warm up (compiles, or loads the cache)
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        run_suite("expert", suite)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu), len(suite.conditions)


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="steps per window")
    parser.add_argument("--windows", type=int, default=5, help="windows per row (median)")
    parser.add_argument("--suite-repeats", type=int, default=3, help="suite runs (median)")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = parser.parse_args()
    prov = provenance("python -m benchmarks.bench_expert " + " ".join(sys.argv[1:]))
    rates = closed_loop_rates(args.steps, args.windows)
    base_wall, base_cpu = rates["Acrobot-v1 (random actions)"]
    print(f"closed loop through predict, one row: median of {args.windows} windows of "
          f"{args.steps} steps")  # fmt: skip
    print(f"{'loop':<36}{'steps/s (wall)':>16}{'steps/s (CPU)':>16}{'x Acrobot (wall)':>18}"
          f"{'x Acrobot (CPU)':>17}")  # fmt: skip
    for name, (wall, cpu) in rates.items():
        print(f"{name:<36}{wall:>16,.0f}{cpu:>16,.0f}{wall / base_wall:>18.2f}"
              f"{cpu / base_cpu:>17.2f}")  # fmt: skip
    wall, cpu, episodes = suite_times(args.suite_repeats)
    print()
    print(f"default suite, expert, batched closed loop (median of {args.suite_repeats} runs)")
    print(f"{'episodes':<10}{'steps':>8}{'wall s':>10}{'CPU s':>10}")
    print(f"{episodes:<10}{2000:>8}{wall:>10.2f}{cpu:>10.2f}")
    if args.json is not None:
        rows = [{"loop": k, "wall": w, "cpu": c} for k, (w, c) in rates.items()]
        suite = {"episodes": episodes, "wall_s": wall, "cpu_s": cpu, "runs": args.suite_repeats}
        write_results(args.json, {"provenance": prov, "steps": args.steps,
                                  "windows": args.windows, "rows": rows,
                                  "suite": suite})  # fmt: skip
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
