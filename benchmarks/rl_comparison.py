"""RL agents against the super-twisting expert on PendubotTrack-v0, measured.

Trains PPO, SAC, TD3, behaviour cloning alone (BC) and BC + PPO fine-tuning with the budgets
of :data:`BUDGETS` over several seeds (``pendubot train``'s code path, the hyperparameters of
``agents/hyperparams``), scores every agent and the expert on the versioned benchmark suite
(:func:`agents.suite.default_suite`, through :func:`agents.evaluate.run_suite`, the path of
``pendubot compare``) and writes:

* ``OUT/table.md``: steady-state RMS tracking error and success rate on the suite's nominal
  conditions, control effort, chattering (torque total variation per second and the share of
  torque power above 5 Hz), success and RMS on the perturbed plants and on the reference
  variations, training env-steps and wall time; mean over seeds with the min-max range;
* ``OUT/learning_curves.png``: median steady-state RMS error on the held-out evaluation starts
  against env-steps (expert data included), with the expert's level on the same starts;
* ``OUT/results.json``: everything above per seed, and the env-steps each method needed to
  reach 2x and 5x the expert's held-out RMS error.

Each (method, seed) job writes ``OUT/runs/METHOD_sSEED/`` and is skipped if already done, so
the script resumes, and disjoint ``--jobs`` lists can run in parallel processes (each with
one torch thread); ``--report`` only aggregates. Usage::

    taskset -c 1 python benchmarks/rl_comparison.py --out benchmarks/results/rl_comparison
    python benchmarks/rl_comparison.py --out DIR --jobs sac:1 td3:1   # in another process
    python benchmarks/rl_comparison.py --out DIR --report
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from agents.evaluate import run_suite
from agents.imitation import BCConfig, make_bc_expert
from agents.learning_curves import CURVES_FILE, shipped_curves_document
from agents.suite import default_suite
from agents.train import TrainOptions, eval_starts, evaluate_starts, train
from pendubot_env import ENV_ID

#: Budget of each method: algorithm, RL env-steps, expert guidance. Sized so that the whole
#: benchmark (6 methods x 3 seeds) fits in about an hour on the shared 2-core machine (two
#: processes, one per core, each with one torch thread).
BUDGETS: dict[str, dict[str, Any]] = {
    "ppo": {"algo": "ppo", "timesteps": 200_000},
    "sac": {"algo": "sac", "timesteps": 30_000},
    "td3": {"algo": "td3", "timesteps": 30_000},
    "bc": {"algo": "ppo", "timesteps": 0, "bc": True},
    "bc+ppo": {"algo": "ppo", "timesteps": 50_000, "bc": True},
    "bc+dagger": {"algo": "ppo", "timesteps": 0, "bc": True, "dagger": 2},
    # five times PPO's budget, one seed (--jobs ppo-1M:0): does PPO get there with more?
    "ppo-1M": {"algo": "ppo", "timesteps": 1_000_000},
}
#: BC settings of the benchmark (overrides of agents/hyperparams/bc.yml).
BC_OVERRIDES = {"epochs": 50}
#: Fine-tuning after BC: 0.4x the PPO step size, so that the first updates, made with a
#: critic fitted only to the expert's returns, move the cloned policy less (docs/rl.md: it
#: still degrades it).
FINETUNE_OVERRIDES = {"learning_rate": 1e-4}
METHOD_ORDER = ("ppo", "sac", "td3", "bc", "bc+ppo", "bc+dagger", "ppo-1M")
#: The methods run by default (every seed); the others are run with --jobs.
DEFAULT_METHODS = ("ppo", "sac", "td3", "bc", "bc+ppo", "bc+dagger")
N_EVAL = 8  # held-out starts for the learning curves
#: The table scores each run's final model (its best held-out checkpoint is in the run dir).
EVALUATED_MODEL = "model.zip"
#: Held-out evaluation episodes of 20 s, as the suite's (metrics over [10, 20] s): a third
#: cheaper than the env's 30 s, evaluation being a large share of the off-policy runs' time.
EVAL_DURATION = 20.0


def _job_dir(out: Path, method: str, seed: int) -> Path:
    return out / "runs" / f"{method}_s{seed}"


def _suite_summary(results: list[Any]) -> dict[str, Any]:
    """Per category: success rate, median steady-state RMS, effort and chattering."""
    out: dict[str, Any] = {}
    for cat in ("nominal", "reference", "plant"):
        rows = [r.metrics for r in results if r.condition.category == cat]
        if not rows:
            continue

        def med(key: str, rows: list[dict[str, Any]] = rows) -> float:
            vals = np.array([float(m[key]) for m in rows])
            vals = vals[np.isfinite(vals)]
            return float(np.median(vals)) if vals.size else math.inf

        out[cat] = {
            "episodes": len(rows),
            "success_rate": float(np.mean([bool(m["success"]) for m in rows])),
            "terminated_rate": float(np.mean([bool(m["terminated"]) for m in rows])),
            "rms_error_median": med("rms_error"),
            "control_effort_median": med("control_effort"),
            "torque_tv_per_s_median": med("torque_tv_per_s"),
            "hf_power_share_median": med("hf_power_share"),
        }
    return out


def run_job(out: Path, method: str, seed: int, scale: float = 1.0) -> dict[str, Any] | None:
    """Train one (method, seed), score it on the suite; cached in its run directory.

    Returns None if another process holds the job's lock file."""
    run = _job_dir(out, method, seed)
    done = run / "job.json"
    if done.is_file():
        return json.loads(done.read_text())
    b = BUDGETS[method]
    config: dict[str, Any] = {"bc": dict(BC_OVERRIDES)}
    if b.get("bc") and b["timesteps"] > 0:
        config.update(FINETUNE_OVERRIDES)
    steps = int(b["timesteps"] * scale)
    if scale != 1.0:
        bc = max(1, round(BCConfig().steps_per_env * scale))
        config["bc"].update({"steps_per_env": bc, "epochs": max(1, round(50 * scale))})
    lock = run.parent / f"{run.name}.lock"
    run.parent.mkdir(parents=True, exist_ok=True)
    try:  # claim the job (another process may be on it); remove stale locks by hand
        os.close(os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        print(f"{run.name}: claimed by another process ({lock}), skipped", flush=True)
        return None
    if run.exists():  # an interrupted job: start it again
        shutil.rmtree(run)
    res = train(TrainOptions(
        # v0, the env and hyperparameter entries this table was measured on (train's default
        # is v1 since issue 15; the v1 comparison is that item 6)
        algo=b["algo"], out=run, env_id=ENV_ID, timesteps=steps, seed=seed, config=config,
        bc=bool(b.get("bc", False)), dagger=b.get("dagger"),
        eval_freq=max(1, steps // 10) if steps else None,
        eval_episodes=N_EVAL, eval_duration=EVAL_DURATION, progress_bar=False, method=method,
    ))  # fmt: skip
    model = run / EVALUATED_MODEL
    t0 = time.perf_counter()
    suite = default_suite()
    results = run_suite(f"{b['algo']}:{model}", suite)
    job = {
        "method": method,
        "seed": seed,
        "algo": b["algo"],
        "rl_env_steps": res.rl_env_steps,
        "expert_env_steps": res.expert_env_steps,
        "env_steps": res.rl_env_steps + res.expert_env_steps,
        "train_wall_time": res.wall_time,
        "suite_wall_time": time.perf_counter() - t0,
        "suite_version": suite.version,
        "evaluated_model": str(model),
        "suite": _suite_summary(results),
        "eval_curve": res.eval_curve,
    }
    done.write_text(json.dumps(job, indent=1, default=float))
    lock.unlink()
    print(f"[{time.strftime('%H:%M:%S')}] {method} seed {seed}: {job['env_steps']} env-steps, "
          f"{res.wall_time:.0f} s, nominal success {job['suite']['nominal']['success_rate']:.2f}, "
          f"RMS {job['suite']['nominal']['rms_error_median']:.3g}", flush=True)  # fmt: skip
    return job


def rescore(out: Path) -> None:
    """Score the final model of finished jobs that were scored on another file (the first
    runs of this benchmark scored ``best_model.zip``); the old scores stay in the job."""
    for path in sorted((out / "runs").glob("*/job.json")):
        job = json.loads(path.read_text())
        if Path(job["evaluated_model"]).name == EVALUATED_MODEL:
            continue
        model = path.parent / EVALUATED_MODEL
        t0 = time.perf_counter()
        results = run_suite(f"{job['algo']}:{model}", default_suite())
        job["suite_checkpoint"] = {"model": job["evaluated_model"], "suite": job["suite"]}
        job["suite"] = _suite_summary(results)
        job["evaluated_model"] = str(model)
        job["suite_wall_time"] = time.perf_counter() - t0
        path.write_text(json.dumps(job, indent=1, default=float))
        nom = job["suite"]["nominal"]
        print(f"rescored {path.parent.name}: nominal success {nom['success_rate']:.2f}, "
              f"RMS {nom['rms_error_median']:.3g}", flush=True)  # fmt: skip


def expert_reference(out: Path) -> dict[str, Any]:
    """The expert on the suite and on the held-out evaluation starts (cached)."""
    path = out / "expert.json"
    if path.is_file():
        ref = json.loads(path.read_text())
        if "heldout_mean_return" not in ref:  # written by an earlier version of this script
            x0, w0 = eval_starts(N_EVAL, {})
            expert = make_bc_expert(BCConfig(), dt=0.01, tau_max=4.0)
            held = evaluate_starts(expert, x0, w0, {"episode_duration": EVAL_DURATION})
            ref["heldout_mean_return"] = held["mean_return"]
            path.write_text(json.dumps(ref, indent=1, default=float))
        return dict(ref)
    t0 = time.perf_counter()
    suite = default_suite()
    results = run_suite("expert", suite)
    x0, w0 = eval_starts(N_EVAL, {})
    expert = make_bc_expert(BCConfig(), dt=0.01, tau_max=4.0)
    held = evaluate_starts(expert, x0, w0, {"episode_duration": EVAL_DURATION})
    ref = {
        "suite": _suite_summary(results),
        "heldout_rms_error_median": held["rms_error_median"],
        "heldout_mean_return": held["mean_return"],
        "suite_wall_time": time.perf_counter() - t0,
    }
    path.write_text(json.dumps(ref, indent=1, default=float))
    return ref


def _steps_to_reach(curve: list[dict[str, Any]], level: float) -> float:
    for rec in curve:
        if rec["success_rate"] == 1.0 and rec["rms_error_median"] <= level:
            return float(rec["env_steps"])
    return math.inf


def _fmt(values: list[float], spec: str = ".3g") -> str:
    v = np.array(values, dtype=float)
    if v.size == 0:
        return "-"
    if not np.all(np.isfinite(v)):
        fin = v[np.isfinite(v)]
        note = f"{v.size - fin.size}/{v.size} inf"
        return note if fin.size == 0 else f"{np.mean(fin):{spec}} ({note})"
    if v.size == 1:
        return f"{v[0]:{spec}}"
    return f"{np.mean(v):{spec}} [{np.min(v):{spec}}, {np.max(v):{spec}}]"


def report(out: Path, jobs: list[dict[str, Any]], expert: dict[str, Any]) -> str:
    """Write table.md, results.json and learning_curves.png; return the table."""
    by: dict[str, list[dict[str, Any]]] = {}
    for j in jobs:
        by.setdefault(j["method"], []).append(j)
    ref_held = float(expert["heldout_rms_error_median"])
    cols = ["method", "seeds", "nominal success", "nominal RMS e (rad)", "effort (N^2 m^2 s)",
            "torque TV (N m/s)", "HF share", "plant success", "plant RMS e (rad)",
            "reference success", "env-steps", "train wall (s)", "steps to 5x expert",
            "steps to 2x expert"]  # fmt: skip
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]

    def row(name: str, entries: list[dict[str, Any]], extra: list[str]) -> None:
        def col(cat: str, key: str) -> list[float]:
            return [float(e["suite"][cat][key]) for e in entries]

        cells = [
            name, str(len(entries)) if extra else "-",
            _fmt(col("nominal", "success_rate"), ".2f"), _fmt(col("nominal", "rms_error_median")),
            _fmt(col("nominal", "control_effort_median")),
            _fmt(col("nominal", "torque_tv_per_s_median")),
            _fmt(col("nominal", "hf_power_share_median"), ".2g"),
            _fmt(col("plant", "success_rate"), ".2f"), _fmt(col("plant", "rms_error_median")),
            _fmt(col("reference", "success_rate"), ".2f"), *extra,
        ]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")

    summary: dict[str, Any] = {"expert": expert, "methods": {}}
    for m in METHOD_ORDER:
        entries = sorted(by.get(m, []), key=lambda e: e["seed"])
        if not entries:
            continue
        s5 = [_steps_to_reach(e["eval_curve"], 5 * ref_held) for e in entries]
        s2 = [_steps_to_reach(e["eval_curve"], 2 * ref_held) for e in entries]
        extra = [
            _fmt([e["env_steps"] for e in entries], ".0f"),
            _fmt([e["train_wall_time"] for e in entries], ".0f"),
            _fmt(s5, ".0f"), _fmt(s2, ".0f"),
        ]  # fmt: skip
        row(m, entries, extra)
        summary["methods"][m] = {"jobs": entries, "steps_to_5x_expert": s5,
                                 "steps_to_2x_expert": s2}  # fmt: skip
    row("expert", [expert], [])
    lines[-1] = lines[-1].rstrip(" |") + " | - | - | - | - |"
    table = "\n".join(lines)
    (out / "table.md").write_text(table + "\n")
    (out / "results.json").write_text(json.dumps(summary, indent=1, default=float))
    _plot(out, by, expert)
    return table


def _plot(out: Path, by: dict[str, list[dict[str, Any]]], expert: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref_held = float(expert["heldout_rms_error_median"])
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    keys = ("rms_error_median", "success_rate", "mean_return")
    colours = {m: f"C{i}" for i, m in enumerate(METHOD_ORDER)}
    for m in METHOD_ORDER:
        for k, e in enumerate(sorted(by.get(m, []), key=lambda e: e["seed"])):
            steps = np.maximum(np.array([r["env_steps"] for r in e["eval_curve"]], float), 1)
            label = m if k == 0 else None
            marker = "o" if len(steps) == 1 else None
            for ax, key in zip(axes, keys, strict=True):
                y = np.array([r[key] for r in e["eval_curve"]], float)
                y = np.where(np.isfinite(y), y, np.nan)
                ax.plot(steps, y, color=colours[m], alpha=0.8, label=label, marker=marker)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("env-steps (expert data included)")
        ax.grid(True, which="both", alpha=0.3)
    ax = axes[0]
    ax.axhline(ref_held, color="k", ls="--", label="expert")
    ax.axhline(5 * ref_held, color="k", ls=":", label="5x expert")
    ax.set_yscale("log")
    ax.set_ylabel("median steady-state RMS error (rad)")
    ax.set_title("tracking error, held-out starts (no point: every start fell)")
    axes[1].set_ylabel("success rate")
    axes[1].set_ylim(-0.05, 1.05)
    axes[1].set_title("success rate, held-out starts")
    if "heldout_mean_return" in expert:
        axes[2].axhline(float(expert["heldout_mean_return"]), color="k", ls="--", label="expert")
    axes[2].set_yscale("log")
    axes[2].set_ylabel("mean return of a 20 s episode")
    axes[2].set_title("return, held-out starts")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=110)
    plt.close(fig)


def _finite(obj: Any) -> Any:
    """``inf``/``nan`` -> None, recursively (strict JSON; ``null`` = no steady state)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


#: Shipped file name of each method's agent (agents/shipped/).
SHIP_FILES = {"ppo": "ppo.zip", "sac": "sac.zip", "td3": "td3.zip", "bc": "bc.zip",
              "bc+ppo": "bc_ppo.zip", "bc+dagger": "bc_dagger.zip",
              "ppo-1M": "ppo_1m.zip"}  # fmt: skip


def ship(out: Path, jobs: list[dict[str, Any]], dest: Path) -> dict[str, Any]:
    """Copy each method's best seed (nominal success, then nominal RMS on the suite) to
    ``dest`` and write ``dest/manifest.json`` with its config and measured metrics, and
    ``dest/curves.json`` with its learning curve (:mod:`agents.learning_curves`)."""
    dest.mkdir(parents=True, exist_ok=True)
    manifest: dict[str, Any] = {
        "note": "Best seed of each method of benchmarks/rl_comparison.py, selected by the "
                "suite's nominal success rate, then its nominal RMS error. Metrics: "
                "agents.suite.default_suite (version below) through agents.evaluate.run_suite.",
        "command": "python benchmarks/rl_comparison.py --out benchmarks/results/rl_comparison"
                   " && python benchmarks/rl_comparison.py --out "
                   "benchmarks/results/rl_comparison --report --ship",
        "agents": {},
    }  # fmt: skip
    for m in METHOD_ORDER:
        entries = [j for j in jobs if j["method"] == m]
        if not entries:
            continue

        def key(j: dict[str, Any]) -> tuple[float, float]:
            nom = j["suite"]["nominal"]
            return (nom["success_rate"], -float(nom["rms_error_median"]))

        best = max(entries, key=key)
        src = Path(best["evaluated_model"])
        shutil.copyfile(src, dest / SHIP_FILES[m])
        run_cfg = json.loads((src.parent / "config.json").read_text())
        manifest["agents"][m] = {
            "file": SHIP_FILES[m],
            "algo": best["algo"],
            "seed": best["seed"],
            "env_steps": best["env_steps"],
            "rl_env_steps": best["rl_env_steps"],
            "expert_env_steps": best["expert_env_steps"],
            "train_wall_time_s": round(float(best["train_wall_time"]), 1),
            "suite_version": best["suite_version"],
            "metrics": best["suite"],
            "hyperparams": run_cfg["hyperparams"],
            "bc_config": run_cfg["bc_config"],
        }
    text = json.dumps(_finite(manifest), indent=1, allow_nan=False)
    (dest / "manifest.json").write_text(text + "\n")
    # their learning curves, package data for agents.learning_curves (report() wrote results)
    curves = shipped_curves_document(json.loads((out / "results.json").read_text()), manifest)
    text = json.dumps(_finite(curves), indent=1, allow_nan=False)
    (dest / CURVES_FILE).write_text(text + "\n")
    return manifest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/rl_comparison"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS),
                        choices=list(METHOD_ORDER))  # fmt: skip
    parser.add_argument("--jobs", nargs="+", default=None,
                        help="explicit METHOD:SEED jobs (default: every method x seed, "
                             "seed-major)")  # fmt: skip
    parser.add_argument("--report", action="store_true", help="only aggregate finished jobs")
    parser.add_argument(
        "--rescore",
        action="store_true",
        help="score the final model of jobs scored on another checkpoint",
    )
    parser.add_argument(
        "--ship",
        action="store_true",
        help="copy each method's best seed to agents/shipped/ (manifest.json)",
    )
    parser.add_argument(
        "--reverse",
        action="store_true",
        help="take the job list from its end (for a second process)",
    )
    parser.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="multiply every budget (a smoke run of the script: --scale 0.01)",
    )
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.jobs:
        todo = [(j.split(":")[0], int(j.split(":")[1])) for j in args.jobs]
    else:
        todo = [(m, s) for s in args.seeds for m in args.methods]
    if args.reverse:
        todo.reverse()
    t0 = time.perf_counter()
    expert = expert_reference(out)
    if not args.report:
        for m, s in todo:
            run_job(out, m, s, args.scale)
    if args.rescore:
        rescore(out)
    jobs = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*/job.json"))]
    table = report(out, jobs, expert)
    print(table)
    if args.ship:
        dest = Path(__file__).resolve().parents[1] / "agents" / "shipped"
        manifest = ship(out, jobs, dest)
        print(f"shipped {sorted(manifest['agents'])} to {dest}")
    print(f"\ntotal wall time of this process: {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
