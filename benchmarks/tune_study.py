"""``pendubot tune``'s run of ``docs/rl.md``: an Optuna study of PPO, and its best trial
against the default entry, both scored on the benchmark suite.

::

    taskset -c 1 python -m benchmarks.tune_study [--trials 8] [--runs DIR] [--root DIR]
        [--rerun]

Three stages, stored in ``benchmarks/results/tune/ppo.json`` with its own provenance
(date, commit, command, CPU affinity, load) as soon as each ends; a stage already in the
file is not run again (``--rerun`` runs them all again), so an interrupted run loses at most the
stage under way:

1. **study**: :func:`agents.rl.tune.tune` for PPO on ``PendubotTrack-v2`` with what ``pendubot
   tune`` does by default (a third of the entry's budget per trial, 5 evaluations of 8
   held-out starts, the median pruner), ``--trials`` trials, sampler seed 0, training seed 0.
   No ``--timeout``: the trials a timeout leaves depend on the machine's speed, a count does
   not, so the table is the same on every machine. The study starts empty (its SQLite file
   under ``RUNS/study`` is removed first).
2. **export**: the best complete trial as an RL Zoo entry (:func:`agents.rl.tune.export_best`),
   copied to ``benchmarks/results/tune/best_ppo.yml``: ``pendubot train --config`` and
   ``python -m rl_zoo3.train --conf-file`` read it.
3. **default against tuned**: ``pendubot train --algo ppo`` at the entry's budget (seed 0),
   once with ``agents/hyperparams/ppo.yml`` as it is and once with the export; the best and
   the final checkpoint of each scored on suite v1 as ``benchmarks.ppo_variants`` scores
   its runs.

``python -m benchmarks.regenerate_docs --slow --only rl-tune-trials`` runs this script and
renders the two tables (``rl-tune-trials``, ``rl-tuned-vs-default``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.ppo_variants import finite_json, load_results
from benchmarks.provenance import ROOT, provenance, write_results

RESULTS = "benchmarks/results/tune/ppo.json"
EXPORT = "benchmarks/results/tune/best_ppo.yml"
ENV_ID = "PendubotTrack-v2"
SAMPLER_SEED = 0
TRIALS = 8
#: the sampled parameters, in the order the table shows them
PARAMS = ("learning_rate", "n_steps", "minibatches", "n_epochs", "gae_lambda", "clip_range",
          "ent_coef", "log_std_init", "width", "gamma")  # fmt: skip


def run_study(trials: int, runs: Path, export: Path) -> dict[str, Any]:
    """Stages 1 and 2: the study from empty, its trials as plain data, and its best complete
    trial written to ``export`` (its overrides as data under ``"config"``)."""
    import optuna

    from agents.rl.config import read_config
    from agents.rl.tune import export_best, tune

    out = runs / "study"
    if out.exists():
        shutil.rmtree(out)  # a study resumed from an earlier run would not be this one
    t0 = time.perf_counter()
    study = tune("ppo", trials=trials, out=out, env_id=ENV_ID, sampler_seed=SAMPLER_SEED,
                 seed=0)  # fmt: skip
    rows = []
    for t in study.trials:
        rows.append({
            "number": t.number, "state": t.state.name.lower(), "value": t.value,
            "evals": len(t.intermediate_values), "params": dict(t.params),
            "best_eval": t.user_attrs.get("best_eval"),
            "rl_env_steps": t.user_attrs.get("rl_env_steps"),
            "wall_time": t.user_attrs.get("wall_time"),
        })  # fmt: skip
    wall = time.perf_counter() - t0
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    config = None
    if complete:
        export_best(study, export, algo="ppo", env_id=ENV_ID)
        config = read_config(export, ENV_ID)
    return {
        "study_name": study.study_name, "env_id": ENV_ID, "trials": rows,
        "best_trial": study.best_trial.number if complete else None, "wall_s": wall,
        "export": EXPORT if complete else None, "config": config,
    }  # fmt: skip


def train_and_score(name: str, config: dict[str, Any], runs: Path) -> dict[str, Any]:
    """Stage 3, one row: ``pendubot train`` at the entry's budget, then suite v1."""
    from agents.rl.config import TrainOptions
    from agents.rl.train import train
    from benchmarks.ppo_variants import best_step, score_policy

    out = runs / name
    t0 = time.perf_counter()
    res = train(TrainOptions(algo="ppo", out=out, env_id=ENV_ID, seed=0, config=config,
                             progress_bar=False, overwrite=True),
                ["tune_study", name])  # fmt: skip
    best = out / "best_model.zip"
    return {
        "name": name, "env_steps": res.rl_env_steps, "train_wall_s": res.wall_time,
        "env_steps_per_s": res.rl_env_steps / res.wall_time,
        "best_env_steps": best_step(res.eval_curve),
        "best": score_policy(f"ppo:{best}") if best.is_file() else None,
        "final": score_policy(f"ppo:{res.model_path}"), "wall_s": time.perf_counter() - t0,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=TRIALS, help=f"trials of the study ({TRIALS})")
    ap.add_argument(
        "--runs",
        type=Path,
        default=Path("runs/tune_study"),
        help="where the study and the run directories go (not committed)",
    )
    ap.add_argument("--root", type=Path, default=ROOT, help="the repository (results files)")
    ap.add_argument("--rerun", action="store_true", help="run the stages already in the file")
    args = ap.parse_args(argv)
    if args.trials < 1:
        ap.error(f"--trials must be >= 1, got {args.trials}")
    path = args.root / RESULTS
    data = {"jobs": {}} if args.rerun else load_results(path)
    command = "python -m benchmarks.tune_study" + (
        f" --trials {args.trials}" if args.trials != TRIALS else ""
    )
    if "study" not in data:
        prov = provenance(command)
        print(f"study: {args.trials} trials ...", flush=True)
        data["study"] = {
            **run_study(args.trials, args.runs, args.root / EXPORT),
            "provenance": prov,
        }
        data["jobs"] = {}  # trained against an earlier study
        data["provenance"] = prov
        write_results(path, finite_json(data))
    study = data["study"]
    if study["best_trial"] is None:
        print("the study has no complete trial: nothing to export or train", file=sys.stderr)
        return 1
    for name, config in (("default", {}), ("tuned", study["config"])):
        if name in data["jobs"]:
            print(f"{name}: in {path.name}, skipped (--rerun runs it again)", flush=True)
            continue
        prov = provenance(command)
        print(f"{name}: training ...", flush=True)
        job = {**train_and_score(name, config, args.runs), "provenance": prov}
        data["jobs"][name] = job
        data["provenance"] = prov
        write_results(path, finite_json(data))
        print(f"{name}: done in {job['wall_s']:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
