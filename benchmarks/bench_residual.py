"""Residual RL over the expert (``pendubot train --residual``): training-env speed and scores.

Two tables:

* ``--speed``: env-steps/s of the residual's training env (expert + zero correction, resets
  included, no learning) under each way of randomising plants and references:
  ``RandomizedSB3VecEnv`` (the batched kernel in groups of rows that share a task) with 4, 8
  and 16 groups of 256 rows, and single Gymnasium envs in the package's wrappers
  (``DomainRandomization``, ``ReferenceVariation``) under SB3's ``DummyVecEnv`` (every row its
  own plant and reference, so its own expert call). Median wall clock and process CPU time over
  three windows (see ``bench_vector.py`` on shared machines).
* ``RUN ...``: each run directory's ``best_model.zip`` and ``model.zip`` and the expert on
  suite v1 (``agents.evaluation.suite.default_suite`` through
  ``agents.evaluation.evaluate.run_suite``, ``summarize_results``): nominal success and median RMS,
  perturbed-plant success and median RMS, reference-variation success, with the training wall time
  of ``summary.json``.

    taskset -c 1 python -m benchmarks.bench_residual --speed
    taskset -c 1 python -m benchmarks.bench_residual runs/residual_s0 runs/residual_s1
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper

from agents.evaluation.evaluate import run_suite, summarize_results
from agents.evaluation.suite import default_suite
from agents.policies.residual import TRAIN_RANDOMIZATION
from agents.rl.randomized_vec_env import RandomizedSB3VecEnv
from agents.rl.residual_env import ResidualVecEnv
from pendubot_env import ENV_ID_V2, ENV_KWARGS
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.wrappers import DomainRandomization, ReferenceVariation

KW = {**ENV_KWARGS[ENV_ID_V2], "episode_duration": 3.0}


class _RowAlpha(VecEnvWrapper):
    """Each DummyVecEnv row's exosystem frequency, as RandomizedSB3VecEnv exposes it."""

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        return self.venv.step_wait()

    @property
    def row_alpha(self) -> np.ndarray:
        return np.array([e.get_wrapper_attr("exo").alpha for e in self.venv.envs])  # type: ignore[attr-defined]


def _wrapped() -> Any:
    env: Any = DomainRandomization(
        PendubotTrackEnv(**KW), scale_ranges=TRAIN_RANDOMIZATION["scale_ranges"],
        value_ranges=TRAIN_RANDOMIZATION["value_ranges"],
    )  # fmt: skip
    return ReferenceVariation(
        env, alpha=TRAIN_RANDOMIZATION["alpha"], amplitude=TRAIN_RANDOMIZATION["amplitude"]
    )


def _rate(venv: Any, seconds: float, windows: int = 3) -> tuple[float, float]:
    venv.seed(0)
    venv.reset()
    a = np.zeros((venv.num_envs, 1), np.float32)
    venv.step(a)
    walls, cpus = [], []
    for _ in range(windows):
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds:
            venv.step(a)
            n += venv.num_envs
        walls.append(n / (time.perf_counter() - t0))
        cpus.append(n / (time.process_time() - c0))
    return float(np.median(walls)), float(np.median(cpus))


def speed(seconds: float) -> None:
    print("| training env (expert + residual 0) | rows | wall env-steps/s | CPU env-steps/s |")
    print("|---|---|---|---|")
    for groups in (4, 8, 16):
        base = RandomizedSB3VecEnv(256, n_groups=groups, **TRAIN_RANDOMIZATION, **KW)
        w, c = _rate(ResidualVecEnv(base, 0.5), seconds)
        print(f"| RandomizedSB3VecEnv, {groups} groups | 256 | {w:,.0f} | {c:,.0f} |")
    for n in (16, 64):
        dummy = _RowAlpha(DummyVecEnv([_wrapped for _ in range(n)]))
        w, c = _rate(ResidualVecEnv(dummy, 0.5), seconds)
        print(f"| DummyVecEnv of wrapped single envs | {n} | {w:,.0f} | {c:,.0f} |")


def _row(label: str, results: list[Any], wall: str) -> str:
    s = summarize_results(results)
    n, p, r = s["nominal"], s["plant"], s["reference"]
    return (
        f"| {label} | {n['success_rate']:.3f} | {n['rms_error_median']:.3g} | "
        f"{p['success_rate']:.3f} | {p['rms_error_median']:.3g} | {r['success_rate']:.3f} | "
        f"{wall} |"
    )


def score(runs: list[Path]) -> None:
    suite = default_suite()
    print(
        "| model | nominal success | nominal RMS (rad) | plant success | plant RMS (rad) | "
        "reference success | train wall (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    print(_row("expert", run_suite("expert", suite), "-"))
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        for name in ("best_model.zip", "model.zip"):
            results = run_suite(f"ppo:{run / name}", suite)
            print(_row(f"{run.name}/{name}", results, f"{summary['wall_time']:.0f}"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path, help="run directories to score")
    parser.add_argument("--speed", action="store_true", help="the training-env speed table")
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args()
    if args.speed:
        speed(args.seconds)
    if args.runs:
        score(args.runs)


if __name__ == "__main__":
    main()
