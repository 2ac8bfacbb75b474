"""RL agents against the super-twisting expert, measured: on PendubotTrack-v2 (the default)
and on v0 (the record of v0's reward bug).

Trains each method of a :class:`Comparison` (:data:`V2`: PPO, SAC, TD3, behaviour cloning
(BC) and BC + DAgger with the package's defaults; :data:`V0`: the same and BC + PPO with the
budgets of that record) over several seeds through ``pendubot train``'s code path and the
hyperparameters of ``agents/hyperparams``, scores every agent and the expert on the
versioned benchmark suite (:func:`agents.evaluation.suite.default_suite`, through
:func:`agents.evaluation.evaluate.run_suite`, the path of ``pendubot compare``) and writes:

* ``OUT/table.md``: steady-state RMS tracking error and success rate on the suite's nominal
  conditions, control effort, chattering (torque total variation per second and the share of
  torque power above 5 Hz), success and RMS on the perturbed plants and on the reference
  variations, training env-steps and wall time; mean over seeds with the min-max range;
* ``OUT/learning_curves.png``: median steady-state RMS error, success rate and return on the
  held-out evaluation starts against env-steps (expert data included), with the expert's
  level on the same starts;
* ``OUT/results.json``: everything above per seed, and the env-steps each method needed to
  reach 2x and 5x the expert's held-out RMS error.

V2 scores each run's best checkpoint (``best_model.zip``, kept by ``pendubot train`` by its
held-out tracking, on starts disjoint from the suite's) and also records the final model's
scores (``suite_final``); V0 scored the final model.

Each (method, seed) job writes ``OUT/runs/METHOD_sSEED/`` and is skipped if already done, so
the script resumes, and disjoint ``--jobs`` lists can run in parallel processes (each with
one torch thread); ``--report`` only aggregates. Usage::

    taskset -c 1 python -m benchmarks.rl_comparison        # v2, benchmarks/results/rl_comparison_v2
    python -m benchmarks.rl_comparison --jobs sac:1 td3:1   # in another process
    python -m benchmarks.rl_comparison --report --ship      # the table; ship the best seeds
    python -m benchmarks.rl_comparison --env PendubotTrack-v0 --report   # the v0 record
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from agents.evaluation.evaluate import run_suite
from agents.evaluation.suite import default_suite
from agents.policies.obs_history import LAW_WRAPPER
from agents.rl.callbacks import eval_starts, evaluate_starts
from agents.rl.config import TrainOptions, load_bc_config, load_hyperparams
from agents.rl.imitation import make_bc_expert
from agents.rl.learning_curves import shipped_curves_document
from agents.rl.train import train
from benchmarks.provenance import ROOT
from benchmarks.ship_agents import (
    MANIFEST_NOTE,
    SWEEP_RECORD,
    read_shipped,
    ship_file,
    write_shipped,
)
from pendubot_env import ENV_ID, ENV_ID_V2, ENV_KWARGS


@dataclass(frozen=True)
class Comparison:
    """One comparison: the env version, its methods and how runs are trained and scored.

    ``budgets`` maps a method to its algorithm, RL env-steps (None: the hyperparameter
    file's ``n_timesteps``, the package default), expert guidance and config overrides;
    ``evaluated`` is the run file the table scores (``model.zip``: the final model;
    ``best_model.zip``: the checkpoint ``pendubot train`` keeps by held-out tracking, on
    starts disjoint from the suite's); ``shipped`` the methods ``--ship`` copies to
    ``agents/shipped/`` (as :func:`ship_file`); ``train_eval`` the held-out evaluation
    settings (None: ``pendubot train``'s defaults).
    """

    env_id: str
    budgets: dict[str, dict[str, Any]]
    default_methods: tuple[str, ...]
    evaluated: str
    out: Path
    shipped: tuple[str, ...]
    train_eval: dict[str, Any] | None = None
    bc_overrides: dict[str, Any] = field(default_factory=dict)
    finetune_overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def methods(self) -> tuple[str, ...]:
        return tuple(self.budgets)


#: BC settings of the v0 benchmark (overrides of agents/hyperparams/bc.yml).
BC_OVERRIDES = {"epochs": 50}
#: Fine-tuning after BC on v0: 0.4x the PPO step size, so that the first updates, made with a
#: critic fitted only to the expert's returns, move the cloned policy less (docs/rl.md: it
#: still degrades it).
FINETUNE_OVERRIDES = {"learning_rate": 1e-4}
N_EVAL = 8  # held-out starts for the learning curves
#: v0: held-out evaluation episodes of 20 s, as the suite's (metrics over [10, 20] s): a
#: third cheaper than the env's 30 s, evaluation being a large share of the off-policy runs'
#: time.
EVAL_DURATION = 20.0

#: The record of the reward bug: v0, budgets sized so that 6 methods x 3 seeds fit
#: in about an hour on the shared 2-core machine, each run's final model scored.
V0 = Comparison(
    env_id=ENV_ID,
    budgets={
        "ppo": {"algo": "ppo", "timesteps": 200_000},
        "sac": {"algo": "sac", "timesteps": 30_000},
        "td3": {"algo": "td3", "timesteps": 30_000},
        "bc": {"algo": "ppo", "timesteps": 0, "bc": True},
        "bc+ppo": {"algo": "ppo", "timesteps": 50_000, "bc": True},
        "bc+dagger": {"algo": "ppo", "timesteps": 0, "bc": True, "dagger": 2},
        # five times PPO's budget, one seed (--jobs ppo-1M:0): does PPO get there with more?
        "ppo-1M": {"algo": "ppo", "timesteps": 1_000_000},
    },
    default_methods=("ppo", "sac", "td3", "bc", "bc+ppo", "bc+dagger"),
    evaluated="model.zip",
    out=Path("benchmarks/results/rl_comparison"),
    shipped=("ppo", "sac", "td3", "bc", "bc+ppo", "bc+dagger", "ppo-1M"),
    train_eval={"eval_episodes": N_EVAL, "eval_duration": EVAL_DURATION, "every": 10},
    bc_overrides=BC_OVERRIDES,
    finetune_overrides=FINETUNE_OVERRIDES,
)

#: The clone with the super-twisting law's terms as inputs (agents.policies.law_obs): ppo.yml's
#: policy_kwargs with a 256x256 actor, the set-up that reached the expert's precision in
#: ``python -m benchmarks.bc_plateau --study dagger``, and PyTorch's default initialisation
#: as there (SB3's orthogonal one, gain sqrt(2), gave 6.1e-4 and 5.8e-4 rad nominal median
#: RMS on seeds 0 and 1, against 3.5e-4 on seed 0 without; docs/rl.md).
_PPO_POLICY = load_hyperparams("ppo")[0]["policy_kwargs"]
LAW_CLONE: dict[str, Any] = {
    "env_wrapper": LAW_WRAPPER,
    "policy_kwargs": {
        **_PPO_POLICY,
        "ortho_init": False,
        "net_arch": {**_PPO_POLICY["net_arch"], "pi": [256, 256]},
    },
}

#: The comparison on v2, the default env of ``pendubot train``: every method
#: with the package's defaults (``pendubot train --algo ALGO [--bc] [--dagger N]``, the
#: hyperparameter files' budgets and held-out evaluation), scored on its best checkpoint.
V2 = Comparison(
    env_id=ENV_ID_V2,
    budgets={
        "ppo": {"algo": "ppo", "timesteps": None},
        "sac": {"algo": "sac", "timesteps": None},
        "td3": {"algo": "td3", "timesteps": None},
        "bc": {"algo": "ppo", "timesteps": 0, "bc": True},
        "bc+dagger": {"algo": "ppo", "timesteps": 0, "bc": True, "dagger": 2},
        # BC, then PPO fine-tuning with bc.yml's clone-keeping settings (critic warm-up,
        # cloning loss, lr 3e-5): 300k RL env-steps (docs/rl.md, "Fine-tuning the clone")
        "bc+ppo": {"algo": "ppo", "timesteps": 300_000, "bc": True},
        # BC alone with the super-twisting law's two terms as inputs (LAW_CLONE) and 512k
        # expert transitions (256 envs x 2000 steps)
        "bc-law": {
            "algo": "ppo",
            "timesteps": 0,
            "bc": True,
            "config": {
                **LAW_CLONE,
                # no value warm-up: BC alone trains no critic that anything uses
                "bc": {"n_envs": 256, "value_warmup": False},
            },
        },
        # the same clone, then PPO fine-tuning with bc.yml's clone-keeping settings, as bc+ppo
        "bc-law+ppo": {
            "algo": "ppo",
            "timesteps": 300_000,
            "bc": True,
            "config": {**LAW_CLONE, "bc": {"n_envs": 256}},
        },
        # a bounded correction of the expert's torque (residual_ppo.yml's 1M env-steps on
        # randomised plants and references), selected every 100k on 20-s episodes
        "residual": {
            "algo": "ppo",
            "timesteps": None,
            "options": {"residual": 0.5, "eval_freq": 100_000, "eval_duration": 20.0},
        },
        # one seed each (--jobs NAME:0): sb3-contrib's algorithms with
        # their hyperparameter files, and SAC on 64 envs at one gradient step per 8
        # transitions (8x the data of the default for the same gradient steps)
        "tqc": {"algo": "tqc", "timesteps": None},
        "crossq": {"algo": "crossq", "timesteps": None},
        "ppo_lstm": {"algo": "ppo_lstm", "timesteps": None},
        "sac-64envs": {
            "algo": "sac",
            "timesteps": 400_000,
            "options": {"n_envs": 64},
            "config": {"train_freq": 64, "gradient_steps": 8, "learning_starts": 10_000},
        },
    },
    default_methods=("ppo", "sac", "td3", "bc", "bc+dagger", "bc+ppo", "residual"),
    evaluated="best_model.zip",
    out=Path("benchmarks/results/rl_comparison_v2"),
    # the methods pendubot sweep does not train; PPO and the off-policy agents are shipped from
    # the sweep's grid (benchmarks.ship_agents: its median seed's final model)
    shipped=("bc", "bc+dagger", "bc+ppo", "residual"),
)
COMPARISONS = {c.env_id: c for c in (V0, V2)}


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


def _job_config(
    cmp: Comparison, method: str, scale: float
) -> tuple[dict[str, Any], int, dict[str, Any]]:
    """The config overrides (``bc`` and the method's), the RL env-steps (the package
    default if the budget says None, times ``scale``) and the extra train options of a
    method."""
    b = cmp.budgets[method]
    config: dict[str, Any] = {"bc": dict(cmp.bc_overrides)}
    if b.get("bc") and b["timesteps"] != 0:
        config.update(cmp.finetune_overrides)
    for key, value in (b.get("config") or {}).items():
        config[key] = {**config["bc"], **value} if key == "bc" else value
    steps = b["timesteps"]
    options = dict(b.get("options") or {})
    if steps is None:  # the package default: the hyperparameter file's budget
        hp, _ = load_hyperparams(
            b["algo"], {}, cmp.env_id, residual=options.get("residual") is not None
        )
        steps = int(hp["n_timesteps"])
    steps = int(steps * scale)
    if scale != 1.0:
        bc_cfg = load_bc_config(config["bc"])
        config["bc"].update({"steps_per_env": max(1, round(bc_cfg.steps_per_env * scale)),
                             "epochs": max(1, round(bc_cfg.epochs * scale))})  # fmt: skip
    return config, steps, options


def _train_evaluation(cmp: Comparison, steps: int) -> dict[str, Any]:
    """The held-out evaluation during training (none if the comparison has none)."""
    if cmp.train_eval is None:
        return {}
    every = int(cmp.train_eval["every"])
    return {
        "eval_freq": max(1, steps // every) if steps else None,
        "eval_episodes": cmp.train_eval["eval_episodes"],
        "eval_duration": cmp.train_eval["eval_duration"],
    }


def _claim(run: Path) -> Path | None:
    """The job's lock file, created; None if another process holds it."""
    lock = run.parent / f"{run.name}.lock"
    run.parent.mkdir(parents=True, exist_ok=True)
    try:  # claim the job (another process may be on it); remove stale locks by hand
        os.close(os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        print(f"{run.name}: claimed by another process ({lock}), skipped", flush=True)
        return None
    return lock


def run_job(
    cmp: Comparison, out: Path, method: str, seed: int, scale: float = 1.0
) -> dict[str, Any] | None:
    """Train one (method, seed), score it on the suite; cached in its run directory.

    Returns None if another process holds the job's lock file."""
    run = _job_dir(out, method, seed)
    done = run / "job.json"
    if done.is_file():
        return dict(json.loads(done.read_text()))
    b = cmp.budgets[method]
    config, steps, options = _job_config(cmp, method, scale)
    evaluation = _train_evaluation(cmp, steps)
    lock = _claim(run)
    if lock is None:
        return None
    if run.exists():  # an interrupted job: start it again
        shutil.rmtree(run)
    res = train(TrainOptions(
        algo=b["algo"], out=run, env_id=cmp.env_id, timesteps=steps, seed=seed, config=config,
        bc=bool(b.get("bc", False)), dagger=b.get("dagger"), progress_bar=False,
        method=method, **{**evaluation, **options},
    ))  # fmt: skip
    job = _score_job(cmp, run, method, seed, res)
    done.write_text(json.dumps(job, indent=1, default=float))
    lock.unlink()
    print(f"[{time.strftime('%H:%M:%S')}] {method} seed {seed}: {job['env_steps']} env-steps, "
          f"{res.wall_time:.0f} s, nominal success {job['suite']['nominal']['success_rate']:.2f}, "
          f"RMS {job['suite']['nominal']['rms_error_median']:.3g}", flush=True)  # fmt: skip
    return job


def _score_job(cmp: Comparison, run: Path, method: str, seed: int, res: Any) -> dict[str, Any]:
    """The trained run ``res`` scored on the suite: the evaluated model (the final one too,
    for the record, if it is another) with the training's figures."""
    algo = cmp.budgets[method]["algo"]
    model = run / cmp.evaluated
    if not model.is_file():  # BC alone: no RL, no checkpoint; the model is the clone
        model = run / "model.zip"
    t0 = time.perf_counter()
    suite = default_suite()
    results = run_suite(f"{algo}:{model}", suite)
    job = {
        "method": method,
        "seed": seed,
        "algo": algo,
        "env_id": cmp.env_id,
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
    if model.name != "model.zip":  # the final model too, for the record
        final = run_suite(f"{algo}:{run / 'model.zip'}", suite)
        job["suite_final"] = _suite_summary(final)
    return job


def expert_reference(cmp: Comparison, out: Path) -> dict[str, Any]:
    """The expert on the suite and on the held-out evaluation starts (cached), with the
    held-out return of ``cmp``'s env version."""
    path = out / "expert.json"
    if path.is_file():
        return dict(json.loads(path.read_text()))
    t0 = time.perf_counter()
    suite = default_suite()
    results = run_suite("expert", suite)
    duration = (cmp.train_eval or {}).get("eval_duration", 30.0)
    kwargs = {**ENV_KWARGS[cmp.env_id], "episode_duration": duration}
    x0, w0 = eval_starts(N_EVAL, kwargs)
    expert = make_bc_expert(load_bc_config(cmp.bc_overrides), dt=0.01, tau_max=4.0)
    held = evaluate_starts(expert, x0, w0, kwargs)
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


def summarize_jobs(
    cmp: Comparison, jobs: list[dict[str, Any]], expert: dict[str, Any]
) -> dict[str, Any]:
    """``results.json``: the jobs per method (in the comparison's order, by seed), the
    env-steps each needed to reach 5x and 2x the expert's held-out RMS error, the expert."""
    ref_held = float(expert["heldout_rms_error_median"])
    summary: dict[str, Any] = {"env_id": cmp.env_id, "expert": expert, "methods": {}}
    for m in cmp.methods:
        entries = sorted((j for j in jobs if j["method"] == m), key=lambda e: e["seed"])
        if entries:
            summary["methods"][m] = {
                "jobs": entries,
                "steps_to_5x_expert": [_steps_to_reach(e["eval_curve"], 5 * ref_held)
                                       for e in entries],
                "steps_to_2x_expert": [_steps_to_reach(e["eval_curve"], 2 * ref_held)
                                       for e in entries],
            }  # fmt: skip
    return summary


def _t_interval(values: list[float]) -> str:
    """The 95 % Student-t confidence interval of the mean over the seeds."""
    v = np.array(values, dtype=float)
    if v.size < 2 or not np.all(np.isfinite(v)):
        return "-"
    from scipy import stats

    half = float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return f"[{max(0.0, v.mean() - half):.2f}, {min(1.0, v.mean() + half):.2f}]"


def comparison_table(summary: dict[str, Any]) -> str:
    """The Markdown table of a ``results.json`` (``table.md``; ``docs/rl.md`` renders the
    same through ``python -m benchmarks.regenerate_docs``): mean over the seeds [min, max], the
    95 % t-interval of the nominal success over the seeds, and the expert's row."""
    cols = ["method", "seeds", "nominal success", "95 % CI (seeds)", "nominal RMS e (rad)",
            "effort (N^2 m^2 s)", "torque TV (N m/s)", "HF share", "plant success",
            "plant RMS e (rad)", "reference success", "env-steps", "train wall (s)",
            "steps to 5x expert", "steps to 2x expert"]  # fmt: skip
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]

    def row(name: str, entries: list[dict[str, Any]], extra: list[str] | None) -> None:
        def col(cat: str, key: str) -> list[float]:
            return [float(e["suite"][cat][key]) for e in entries]

        success = col("nominal", "success_rate")
        cells = [
            name, str(len(entries)) if extra else "-", _fmt(success, ".2f"),
            _t_interval(success) if extra else "-", _fmt(col("nominal", "rms_error_median")),
            _fmt(col("nominal", "control_effort_median")),
            _fmt(col("nominal", "torque_tv_per_s_median")),
            _fmt(col("nominal", "hf_power_share_median"), ".2g"),
            _fmt(col("plant", "success_rate"), ".2f"), _fmt(col("plant", "rms_error_median")),
            _fmt(col("reference", "success_rate"), ".2f"), *(extra or ["-"] * 4),
        ]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")

    for m, res in summary["methods"].items():
        entries = res["jobs"]
        row(m, entries, [
            _fmt([e["env_steps"] for e in entries], ".0f"),
            _fmt([e["train_wall_time"] for e in entries], ".0f"),
            _fmt(res["steps_to_5x_expert"], ".0f"), _fmt(res["steps_to_2x_expert"], ".0f"),
        ])  # fmt: skip
    row("expert", [summary["expert"]], None)
    return "\n".join(lines)


def report(cmp: Comparison, out: Path, jobs: list[dict[str, Any]], expert: dict[str, Any]) -> str:
    """Write table.md, results.json and learning_curves.png; return the table."""
    summary = summarize_jobs(cmp, jobs, expert)
    table = comparison_table(summary)
    (out / "table.md").write_text(table + "\n")
    (out / "results.json").write_text(json.dumps(summary, indent=1, default=float))
    by = {m: res["jobs"] for m, res in summary["methods"].items()}
    _plot(cmp, out, by, expert)
    return table


def _plot(
    cmp: Comparison, out: Path, by: dict[str, list[dict[str, Any]]], expert: dict[str, Any]
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref_held = float(expert["heldout_rms_error_median"])
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    keys = ("rms_error_median", "success_rate", "mean_return")
    colours = {m: f"C{i}" for i, m in enumerate(cmp.methods)}
    for m in cmp.methods:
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
    duration = (cmp.train_eval or {}).get("eval_duration", 30.0)
    axes[2].set_ylabel(f"mean return of a {duration:g} s episode ({cmp.env_id})")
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


def ship(cmp: Comparison, out: Path, jobs: list[dict[str, Any]], dest: Path) -> dict[str, Any]:
    """Copy each shipped method's best seed (nominal success, then nominal RMS on the suite)
    to ``dest`` and write its entry in ``dest/manifest.json`` (config and measured metrics) and
    its learning curve in ``dest/curves.json`` (:mod:`agents.rl.learning_curves`), atomically
    (:func:`benchmarks.ship_agents.write_shipped`). The manifest's other entries are kept:
    those that ``benchmarks.ship_agents`` shipped from a sweep (their ``"sweep"`` record), which
    this never replaces (a ``ValueError`` if a method would), and those of methods that the
    comparison no longer ships."""
    dest.mkdir(parents=True, exist_ok=True)
    command = f"python -m benchmarks.rl_comparison --env {cmp.env_id} --out {cmp.out}"
    old, old_curves = read_shipped(dest)
    agents: dict[str, Any] = dict(old["agents"])
    copies: dict[str, Path] = {}
    shipped: list[str] = []
    for m in cmp.methods:
        entries = [j for j in jobs if j["method"] == m]
        if not entries or m not in cmp.shipped:
            continue
        if SWEEP_RECORD in agents.get(m, {}):
            raise ValueError(f"{m} was shipped from a sweep (benchmarks.ship_agents); not replaced")

        def key(j: dict[str, Any]) -> tuple[float, float]:
            nom = j["suite"]["nominal"]
            return (nom["success_rate"], -float(nom["rms_error_median"]))

        best = max(entries, key=key)
        src = Path(best["evaluated_model"])
        copies[ship_file(m)] = src
        shipped.append(m)
        run_cfg = json.loads((src.parent / "config.json").read_text())
        agents[m] = {
            "file": ship_file(m),
            "algo": best["algo"],
            "env_id": cmp.env_id,
            "checkpoint": src.name,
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
    manifest = {
        "note": MANIFEST_NOTE,
        "command": f"{command} && {command} --report --ship",
        "env_id": cmp.env_id,
        "agents": agents,
    }
    # their learning curves, package data for agents.rl.learning_curves (report() wrote results)
    ours = {"agents": {m: agents[m] for m in shipped}}
    curves = shipped_curves_document(json.loads((out / "results.json").read_text()), ours)
    every = {**old_curves["agents"], **curves["agents"]}  # the kept entries' curves too
    curves["agents"] = {n: every[n] for n in agents if n in every}
    write_shipped(dest, _finite(manifest), _finite(curves), copies)
    return manifest


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.rl_comparison", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--env",
        default=V2.env_id,
        choices=sorted(COMPARISONS),
        help="the comparison: v2 (default) or v0 (the record of the reward bug)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="results directory (default: the comparison's, under benchmarks/results/)",
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument(
        "--methods",
        nargs="+",
        default=None,
        help="methods of the comparison (default: its default methods)",
    )
    parser.add_argument(
        "--jobs",
        nargs="+",
        default=None,
        help="explicit METHOD:SEED jobs (default: every method x seed, seed-major)",
    )
    parser.add_argument("--report", action="store_true", help="only aggregate finished jobs")
    parser.add_argument(
        "--ship",
        action="store_true",
        help="copy each shipped method's best seed to agents/shipped/ (manifest.json; the "
        "methods the sweep does not train, the others kept)",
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
    return parser


def _todo(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[tuple[str, int]]:
    """The (method, seed) jobs the arguments name, checked (a parser error if not)."""
    cmp = COMPARISONS[args.env]
    if args.jobs:
        try:
            todo = [(j.split(":")[0], int(j.split(":")[1])) for j in args.jobs]
        except (IndexError, ValueError):
            parser.error(f"--jobs: METHOD:SEED pairs, got {args.jobs}")
    else:
        todo = [(m, s) for s in args.seeds for m in (args.methods or cmp.default_methods)]
    unknown = sorted({m for m, _ in todo} - set(cmp.methods))
    if unknown:
        parser.error(
            f"methods {unknown} are not in the {cmp.env_id} comparison: {list(cmp.methods)}"
        )
    if not args.scale > 0:
        parser.error(f"--scale must be positive, got {args.scale}")
    if args.reverse:
        todo.reverse()
    return todo


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    cmp = COMPARISONS[args.env]
    todo = _todo(parser, args)
    th.set_num_threads(1)
    out = args.out or ROOT / cmp.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    expert = expert_reference(cmp, out)
    if not args.report:
        for m, s in todo:
            run_job(cmp, out, m, s, args.scale)
    jobs = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*/job.json"))]
    if not jobs:  # --report on a directory without runs (results.json holds the old ones)
        print(f"no finished jobs under {out / 'runs'}: nothing to report", file=sys.stderr)
        return 2
    table = report(cmp, out, jobs, expert)
    print(table)
    if args.ship:
        manifest = ship(cmp, out, jobs, ROOT / "agents" / "shipped")
        print(f"shipped {sorted(manifest['agents'])} to {ROOT / 'agents' / 'shipped'}")
    print(f"\ntotal wall time of this process: {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
