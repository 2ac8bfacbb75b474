"""The default PPO hyperparameters against a ``pendubot tune`` export, both scored on suite v1.

::

    python benchmarks/tuned_vs_default.py --config best_ppo.yml [--seeds 0 1] [--out DIR]

Trains ``pendubot train --algo ppo`` (PendubotTrack-v1, the entry's budget, 256 batched envs)
once with ``agents/hyperparams/ppo.yml`` as it is and once with ``--config FILE`` (the tuned
entry), for each seed; scores each run's ``best_model.zip`` (the checkpoint kept by the
held-out tracking evaluation) on the benchmark suite (:func:`agents.suite.default_suite`,
version 1) through :func:`agents.evaluate.run_suite`, and prints a table per suite category.
Run it pinned to one core (``taskset -c 1``); it takes a few minutes per run.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluate import run_suite
from agents.suite import default_suite
from agents.train import TrainOptions, read_config, train
from pendubot_env import ENV_ID_V1


def suite_summary(results: list[Any]) -> dict[str, dict[str, float]]:
    """Per category: episodes, success rate, termination rate, median steady-state RMS."""
    out: dict[str, dict[str, float]] = {}
    for cat in ("nominal", "reference", "plant"):
        rows = [r.metrics for r in results if r.condition.category == cat]
        if not rows:
            continue
        rms = np.array([float(m["rms_error"]) for m in rows])
        rms = rms[np.isfinite(rms)]
        out[cat] = {
            "episodes": len(rows),
            "success_rate": float(np.mean([bool(m["success"]) for m in rows])),
            "terminated_rate": float(np.mean([bool(m["terminated"]) for m in rows])),
            "rms_error_median": float(np.median(rms)) if rms.size else math.inf,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, required=True, help="pendubot tune --export file")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--timesteps", type=int, default=None, help="default: the entry's")
    ap.add_argument("--out", type=Path, default=Path("runs/tuned_vs_default"))
    args = ap.parse_args(argv)
    tuned = read_config(args.config, ENV_ID_V1)
    rows = []
    for name, cfg in (("default", {}), ("tuned", tuned)):
        for seed in args.seeds:
            run = args.out / f"{name}_s{seed}"
            done = run / "job.json"
            if done.is_file():
                job = json.loads(done.read_text())
            else:
                res = train(TrainOptions(algo="ppo", out=run, env_id=ENV_ID_V1,
                                         timesteps=args.timesteps, seed=seed, config=cfg,
                                         progress_bar=False, overwrite=True))  # fmt: skip
                t0 = time.perf_counter()
                suite = default_suite()
                results = run_suite(f"ppo:{run / 'best_model.zip'}", suite)
                job = {"name": name, "seed": seed, "rl_env_steps": res.rl_env_steps,
                       "train_wall_time": res.wall_time, "suite_version": suite.version,
                       "suite_wall_time": time.perf_counter() - t0,
                       "suite": suite_summary(results)}  # fmt: skip
                done.write_text(json.dumps(job, indent=1, default=float))
            rows.append(job)
            print(f"[{time.strftime('%H:%M:%S')}] {name} seed {seed}: {job['rl_env_steps']} "
                  f"env-steps in {job['train_wall_time']:.0f} s", flush=True)  # fmt: skip
    print(f"\nsuite v{rows[0]['suite_version']}, best_model.zip of each run\n")
    print(
        "| hyperparameters | seed | env-steps | train s | category | episodes | success | "
        "terminated | median RMS (rad) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for job in rows:
        for cat, m in job["suite"].items():
            print(f"| {job['name']} | {job['seed']} | {job['rl_env_steps']} | "
                  f"{job['train_wall_time']:.0f} | {cat} | {m['episodes']} | "
                  f"{m['success_rate']:.2f} | {m['terminated_rate']:.2f} | "
                  f"{m['rms_error_median']:.4g} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
