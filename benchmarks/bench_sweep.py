"""The overhead of ``pendubot sweep`` per job, and each algorithm's env-steps/s for the cost
of a full comparison.

Two measurements, printed as tables:

* overhead: a grid of ``--algos`` x ``--seeds`` at ``--timesteps`` on ONE local worker (so
  that the jobs run one after the other): the sweep's wall time minus the sum of the jobs'
  training wall times (``summary.json``), divided by the jobs. It holds the cluster's start,
  the dispatch of each job, the set-up of each run before its clock starts (hyperparameters,
  env, model) and the writing of ``result.json``; target under 5 s per job;
* rates (``--rates``): each algorithm of ``--rate-algos`` trained for ``--rate-steps``
  env-steps with its standard hyperparameters (off-policy learning from the first steps,
  ``learning_starts`` 100, so that the gradient steps are in the rate), in this process,
  one core, its env-steps/s, and the core-hours of ``--seeds-full`` seeds of its standard
  budget (``n_timesteps``) at that rate: an estimate, evaluations at the standard cadence
  included only as far as the short run had them.

Run it on a machine as quiet as you can get::

    python -m benchmarks.bench_sweep [--rates] [--json FILE]

``--json FILE`` also writes the measurements with their provenance (date, commit, command,
CPU affinity, load, CPU kind, versions: :func:`benchmarks.provenance.provenance`, taken before
the first measurement), atomically (:func:`benchmarks.provenance.write_results`).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from agents.rl.config import TrainOptions, load_hyperparams
from agents.rl.sweep import SweepSpec, parse_list, run_sweep
from agents.rl.train import train
from benchmarks.provenance import provenance, write_results


def overhead(algos: tuple[str, ...], seeds: tuple[int, ...], timesteps: int) -> dict[str, Any]:
    """The grid on one worker; prints its table and returns the numbers."""
    with tempfile.TemporaryDirectory() as tmp:
        spec = SweepSpec(algos=algos, seeds=seeds, out=Path(tmp) / "sweep", timesteps=timesteps)
        outcome = run_sweep(spec, workers=1)
    rows = sorted(outcome.results, key=lambda r: (r["algo"], r["seed"]))
    print("| job | env-steps | training wall, s | task wall, s |\n|---|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['algo']} s{r['seed']} | {r['env_steps']:,} | {r['wall_time']:.1f} | "
            f"{r['job_wall_time']:.1f} |"
        )
    train_sum = sum(r["wall_time"] for r in rows)
    per_job = (outcome.wall_time - train_sum) / len(rows)
    print(
        f"\nsweep wall {outcome.wall_time:.1f} s, training {train_sum:.1f} s, "
        f"{len(rows)} jobs on one worker: overhead {per_job:.2f} s per job (target < 5 s)"
    )
    jobs = [
        {k: r[k] for k in ("algo", "seed", "env_steps", "wall_time", "job_wall_time")} for r in rows
    ]
    return {
        "timesteps": timesteps,
        "jobs": jobs,
        "sweep_wall_s": round(outcome.wall_time, 2),
        "training_wall_s": round(train_sum, 2),
        "overhead_per_job_s": round(per_job, 2),
    }


def rates(algos: tuple[str, ...], steps: int, seeds_full: int) -> dict[str, Any]:
    """Each algorithm's env-steps/s on a short run; prints its table, returns the numbers."""
    print(
        "\n| algorithm | env-steps | wall, s | env-steps/s | standard budget | "
        f"core-hours, {seeds_full} seeds |\n|---|---:|---:|---:|---:|---:|"
    )
    rows, total = [], 0.0
    for algo in algos:
        hp, _ = load_hyperparams(algo)
        on_policy = algo in ("ppo", "ppo_lstm")
        cfg = {} if on_policy else {"learning_starts": 100}
        n = max(steps, 32768) if on_policy else steps  # two of PPO's 16384-step rollouts
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            opts = TrainOptions(
                algo=algo,
                out=Path(tmp) / "r",
                timesteps=n,
                config=cfg,
                eval_freq=10**9,
                progress_bar=False,
            )
            res = train(opts)
            wall = time.perf_counter() - t
        rate = res.rl_env_steps / res.wall_time
        budget = int(hp["n_timesteps"])
        hours = seeds_full * budget / rate / 3600
        total += hours
        print(
            f"| {algo} | {res.rl_env_steps:,} | {wall:.1f} | {rate:,.0f} | {budget:,} | "
            f"{hours:.2f} |"
        )
        rows.append(
            {
                "algo": algo,
                "env_steps": res.rl_env_steps,
                "wall_s": round(wall, 2),
                "env_steps_per_s": round(rate, 1),
                "standard_budget": budget,
                "core_hours": round(hours, 3),
            }
        )
    print(f"\nthe grid's estimate: {total:.2f} core-hours (standard budgets, {seeds_full} seeds)")
    return {"seeds": seeds_full, "algos": rows, "core_hours": round(total, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", default="ppo,td3")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--timesteps", type=int, default=4096)
    parser.add_argument("--rates", action="store_true", help="also measure env-steps/s")
    parser.add_argument("--rate-algos", default="ppo,sac,td3", dest="rate_algos")
    parser.add_argument(
        "--rate-steps",
        type=int,
        default=3000,
        dest="rate_steps",
        help="env-steps per off-policy rate run (PPO: two rollouts)",
    )
    parser.add_argument("--seeds-full", type=int, default=5, dest="seeds_full")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()
    prov = provenance(" ".join(["python", "-m", "benchmarks.bench_sweep", *sys.argv[1:]]))
    t_start = time.perf_counter()
    res: dict[str, Any] = {
        "overhead": overhead(
            parse_list(args.algos, "--algos"),
            parse_list(args.seeds, "--seeds", int),
            args.timesteps,
        )
    }
    if args.rates:
        res["rates"] = rates(
            parse_list(args.rate_algos, "--rate-algos"), args.rate_steps, args.seeds_full
        )
    if args.json is not None:
        prov["wall_seconds"] = round(time.perf_counter() - t_start, 1)
        write_results(args.json, {"provenance": prov, **res})


if __name__ == "__main__":
    main()
