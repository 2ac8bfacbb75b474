"""Where one batched step's time goes: the parts of ``PendubotTrackVectorEnv.step`` at N envs.

Times, by process CPU time (best of 5 windows of ``--reps`` calls each), the whole vector-env
step and each of its parts on the same batch, through the batch's public API: the action check,
the RK4 integration (:func:`pendubot_env.batch.integrate`), the rest of
:meth:`~pendubot_env.batch.PendubotBatch.step` (the compiled ``batch_finish``, the clipping and
the output arrays: the batch's step less its RK4) and the ``info`` dict. Run it on one core::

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
from pendubot_env.batch import PendubotBatch, integrate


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


def parts(env: Any, actions: np.ndarray, reps: int) -> dict[str, float]:
    """The parts of the vector env's step, timed through the batch's public API: the action
    check, the RK4 (:func:`pendubot_env.batch.integrate`), the rest of
    :meth:`~pendubot_env.batch.PendubotBatch.step` (the compiled ``batch_finish``, the
    clipping and the output arrays: the batch's step less its RK4, on a twin batch so that
    the env's episodes are left as they are) and ``info``."""
    b = env.unwrapped.batch
    n = b.num_envs
    a = b.check_actions(actions[0])
    tau = np.clip(a, -1.0, 1.0) * b.params.tau_max
    rec = b.config.kernel_record(b.params, b.exo)
    twin = PendubotBatch(n, b.config, b.params, b.exo)
    twin.seed_rows(np.arange(n), list(range(n)))
    twin.reset_rows(np.arange(n))
    rk4 = best_time(lambda: integrate(b.s, tau, rec), reps)
    return {
        "check_actions": best_time(lambda: b.check_actions(actions[0]), reps),
        "batch_integrate (RK4)": rk4,
        "batch_finish and the rest of `PendubotBatch.step`": best_time(lambda: twin.step(a), reps)
        - rk4,
        "info()": best_time(b.info, reps),
    }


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
    calls = [0]

    def step() -> None:
        env.step(actions[calls[0] % len(actions)])
        calls[0] += 1

    whole = best_time(step, args.reps)
    measured = parts(env, actions, args.reps)
    rows = [("whole `step`", whole), *measured.items(),
            ("the rest (Python, allocations, flags)", whole - sum(measured.values()))]  # fmt: skip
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
