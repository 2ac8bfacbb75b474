"""Where one batched step's time goes: the parts of ``PendubotTrackVectorEnv.step`` at N envs.

Times, by process CPU time (best of 5 windows of ``--reps`` calls each), the whole vector-env
step and each of its parts on the same batch: the action check, the RK4 integration
(``batch_integrate``), the rest of the task (``batch_finish``) and the ``info`` dict. Run it on
one core::

    taskset -c 0 python -m benchmarks.bench_step_profile [--num-envs 4096] [--reps 200]
        [--json FILE]

Prints a Markdown table (microseconds per call, nanoseconds per env-step and the share of the
whole step). ``--json FILE`` also writes it with its provenance (date, commit, command, CPU
affinity, load): ``docs/performance.md``'s table is rendered from
``benchmarks/results/bench_step_profile/results.json`` by ``python -m benchmarks.regenerate_docs``
(``--slow --only performance-step-profile`` re-measures it).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pendubot_env  # noqa: F401  (registers the ids)
from benchmarks.provenance import provenance, write_results
from pendubot_env import batch as batch_module


def best_time(f: Callable[[], object], reps: int) -> float:
    """Best per-call process time over 5 windows of ``reps`` calls, in microseconds."""
    f()
    best = float("inf")
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(reps):
            f()
        best = min(best, (time.process_time() - t0) / reps)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--reps", type=int, default=200)
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()
    if args.json is not None:
        prov: dict[str, Any] = provenance(
            " ".join(["python", "-m", "benchmarks.bench_step_profile", *sys.argv[1:]])
        )
    t_start = time.perf_counter()
    n = args.num_envs
    env = gym.make_vec("PendubotTrack-v2", num_envs=n, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (50, n, 1)).astype(np.float32)
    b = env.unwrapped.batch  # type: ignore[attr-defined]
    calls = [0]

    def step() -> None:
        env.step(actions[calls[0] % len(actions)])
        calls[0] += 1

    whole = best_time(step, args.reps)
    a = b.check_actions(actions[0])
    act = np.empty((2, n))
    np.clip(a, -1.0, 1.0, out=act[0])
    act[1] = act[0] * b.params.tau_max
    y = batch_module.integrate(b.s, act[1], b._rec)
    resetting = np.zeros(n, dtype=np.bool_)

    def finish() -> None:
        obs = np.empty((n, 6), dtype=np.float32)
        out = np.empty((batch_module._task.OUT_SIZE, n))
        batch_module._task.batch_finish(b.s.copy(), b.k.copy(), b._rec, y, act, resetting, obs, out)

    parts = {
        "check_actions": best_time(lambda: b.check_actions(actions[0]), args.reps),
        "batch_integrate (RK4)": best_time(
            lambda: batch_module.integrate(b.s, act[1], b._rec), args.reps
        ),
        "batch_finish (+ its input copies)": best_time(finish, args.reps),
        "info()": best_time(b.info, args.reps),
    }
    rows = [("whole `step`", whole), *parts.items(),
            ("the rest (Python, allocations, flags)", whole - sum(parts.values()))]  # fmt: skip
    res = {"num_envs": n, "reps": args.reps, "rows": [list(r) for r in rows]}
    print(f"N = {n}, best of 5 x {args.reps} calls, process CPU time")
    print()
    print(table(res))
    if args.json is not None:
        prov["wall_seconds"] = round(time.perf_counter() - t_start, 1)
        res["provenance"] = prov
        write_results(args.json, res)


def table(res: dict[str, Any]) -> str:
    """The Markdown table of :func:`main`'s results (``rows``: name, microseconds per call;
    the first row is the whole step)."""
    n = res["num_envs"]
    whole = res["rows"][0][1]
    lines = ["| part | us per call | ns per env-step | share of the step |", "|---|---|---|---|"]
    for name, us in res["rows"]:
        lines.append(f"| {name} | {us:.0f} | {1000 * us / n:.1f} | {100 * us / whole:.0f} % |")
    lines.append(f"| env-steps/s | {n / whole * 1e6:,.0f} | | |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
