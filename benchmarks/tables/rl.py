"""The generated tables of ``docs/rl.md``: the reward's returns on prescribed trajectories
(cheap, checked in CI), and the RL runs (slow: rendered from the committed results of
``benchmarks.rl_comparison``, ``benchmarks.ppo_variants``, ``benchmarks.tune_study`` and
``benchmarks.bench_residual``)."""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.ppo_variants import TABLES as VARIANT_TABLES
from benchmarks.ppo_variants import VARIANTS, iqm, iqm_ci, results_file
from benchmarks.provenance import provenance, write_results
from benchmarks.tables.common import (
    SlowTable,
    cell,
    json_script_measure,
    num,
    run_module,
    script_measure,
    script_table,
    span_note,
)

_TRAJECTORIES = (
    ("falling", "`q2 = w2` exactly while `q1` falls from pi/2 to 0 in 1.2 s"),
    ("balancing", "arm up, link 2 vertical, `q2 = 0` (no tracking)"),
    ("solved", "the solution: `q2 = w2`, `q1 = pi/2 - w2`"),
)


def _returns(env_kwargs: dict[str, Any], gamma: float) -> dict[str, tuple[float, int]]:
    """The prescribed trajectories' (return, steps) on the task ``env_kwargs`` (amplitude 1)."""
    import numpy as np

    from pendubot_env.env import task_spec
    from pendubot_env.reward_trajectories import prescribed_return, reward_trajectories

    config, _, exo = task_spec(**env_kwargs)
    w0 = np.array([0.0, 1.0])  # the paper's reference: amplitude 1 rad
    traj = reward_trajectories(config, exo, w0)
    return {k: prescribed_return(traj[k], config, exo, w0, gamma) for k, _ in _TRAJECTORIES}


def _episode_return(env_id: str, seed: int, expert: bool) -> tuple[float, int]:
    """Return and length of one episode: the expert (``make_policy("expert")``) or uniform
    random actions (``action_space.sample()`` seeded with ``seed``)."""
    import gymnasium as gym
    import numpy as np

    import pendubot_env  # noqa: F401
    from agents.policies.registry import make_policy

    with warnings.catch_warnings():  # v1 is "out of date" (v2 is the default): intended here
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(env_id)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    policy = make_policy("expert") if expert else None
    state, start, done, total, n = None, True, False, 0.0, 0
    while not done:
        if policy is None:
            a = env.action_space.sample()
        else:
            a, state = policy.predict(obs, state, np.array([start]), deterministic=True)
        start = False
        obs, r, term, trunc, _ = env.step(a)
        total, n, done = total + float(r), n + 1, term or trunc
    env.close()
    return total, n


def rl_returns_v1() -> str:
    """Returns on v1 and v0 of the prescribed trajectories, the expert and random actions."""
    from pendubot_env.config import V1_REWARD

    v1, v0 = _returns(dict(V1_REWARD), 1.0), _returns({}, 1.0)
    lines = ["| trajectory (amplitude 1 rad, 30 s) | return on v1 | on v0 |", "|---|---|---|"]
    for key, label in _TRAJECTORIES:
        (r1, n1), (r0, _) = v1[key], v0[key]
        end = f" (terminates at {n1 * 0.01:.2f} s)" if n1 < 3000 else ""
        lines.append(f"| {label}{end} | {r1:.0f} | {r0:.0f} |")
    expert = [_episode_return("PendubotTrack-v1", s, True)[0] / 3000 for s in range(4)]
    lines.append("| the expert (`make_policy(\"expert\")`, 30-s episodes, seeds 0-3) | "
                 f"{min(expert):.3f}-{max(expert):.3f} x 3000 | |")  # fmt: skip
    rnd = [_episode_return("PendubotTrack-v1", s, False) for s in range(5)]
    steps = [n for _, n in rnd]
    lines.append(f"| uniform random actions (seeds 0-4, falls in {min(steps)}-{max(steps)} steps)"
                 f" | {min(r for r, _ in rnd):.0f}-{max(r for r, _ in rnd):.0f} | |")  # fmt: skip
    return "\n".join(lines)


def rl_returns_v2() -> str:
    """Returns of the prescribed trajectories on v2 (gamma 1, 0.99, 0.995) and v1 (0.99)."""
    from pendubot_env.config import V1_REWARD, V2_REWARD

    cols = [_returns(dict(V2_REWARD), g) for g in (1.0, 0.99, 0.995)]
    cols.append(_returns(dict(V1_REWARD), 0.99))
    lines = [
        "| trajectory (amplitude 1 rad, 30 s) | v2, gamma 1 | v2, gamma 0.99 | v2, gamma 0.995 "
        "| v1, gamma 0.99 |",
        "|---|---|---|---|---|",
    ]
    for key, label in _TRAJECTORIES:
        cells = [f"{r:.0f}" if r >= 100 else f"{r:.3g}" for r in (c[key][0] for c in cols)]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --- benchmarks/rl_comparison.py: v2 (the default, 3 seeds, about an hour) and the v0 record
RL_DIR = "benchmarks/results/rl_comparison_v2"
RL_RESULTS = f"{RL_DIR}/results.json"
RL_PROVENANCE = f"{RL_DIR}/provenance.json"
RL_COMMAND = "python -m benchmarks.rl_comparison"
RL_V0_DIR = "benchmarks/results/rl_comparison"
RL_V0_RESULTS = f"{RL_V0_DIR}/results.json"
RL_V0_PROVENANCE = f"{RL_V0_DIR}/provenance.json"
RL_V0_COMMAND = f"python -m benchmarks.rl_comparison --env PendubotTrack-v0 --out {RL_V0_DIR}"


def _rl_measure(
    command: str, rel_dir: str, env_args: tuple[str, ...] = ()
) -> Callable[[Path], None]:
    """Re-run an RL comparison (about an hour) into ``root / rel_dir`` and its report, and
    record the provenance (``command`` is how the committed provenance names the run)."""

    def measure(root: Path) -> None:
        prov = provenance(command)
        t0 = time.perf_counter()
        run_args = [*env_args, "--out", str(root / rel_dir)]
        run_module("rl_comparison", *run_args)
        run_module("rl_comparison", *run_args, "--report")
        prov["wall_seconds"] = round(time.perf_counter() - t0, 1)
        write_results(root / rel_dir / "provenance.json", prov)

    measure.__name__ = "measure_rl_" + Path(rel_dir).name
    return measure


measure_rl = _rl_measure(RL_COMMAND, RL_DIR)
measure_rl_v0 = _rl_measure(RL_V0_COMMAND, RL_V0_DIR, ("--env", "PendubotTrack-v0"))


def rl_table(res: dict[str, Any]) -> str:
    """The whole comparison table (``benchmarks/rl_comparison.py``'s ``table.md``)."""
    from benchmarks.rl_comparison import comparison_table  # torch: only when rendered

    return str(comparison_table(res))


def rl_seeds(method: str) -> Callable[[dict[str, Any]], str]:
    """One method of the RL comparison with the package defaults, per seed: its best
    checkpoint and its final model (the same model for BC, which has no RL phase)."""

    def render(res: dict[str, Any]) -> str:
        lines = [
            "| seed | train wall (s) | env-steps | model | nominal success | nominal RMS e (rad) "
            "| reference success | plant success | plant RMS e (rad) |",
            "|---|---|---|---|---|---|---|---|---|",
        ]

        def cells(suite: dict[str, Any]) -> str:
            nom = suite["nominal"]
            n = round(nom["success_rate"] * nom["episodes"])
            return (
                f"{nom['success_rate']:.2f} ({n}/{nom['episodes']}) | "
                f"{cell(nom['rms_error_median'], '.3g')}"
                f" | {suite['reference']['success_rate']:.2f} | "
                f"{suite['plant']['success_rate']:.2f} | "
                f"{cell(suite['plant']['rms_error_median'], '.3g')}"
            )

        for job in res["methods"][method]["jobs"]:
            lines.append(
                f"| {job['seed']} | {job['train_wall_time']:.0f} | {job['env_steps']} | best "
                f"| {cells(job['suite'])} |"
            )
            if job.get("suite_final") is not None:
                lines.append(f"| {job['seed']} | | | final | {cells(job['suite_final'])} |")
        lines.append(f"| expert | | | | {cells(res['expert']['suite'])} |")
        return "\n".join(lines)

    render.__name__ = f"rl_seeds_{method}"
    return render


rl_ppo_seeds = rl_seeds("ppo")


# --- benchmarks/rl_comparison.py, the expert-guided clone with the law's terms as inputs
LAW_DIR = "benchmarks/results/rl_comparison_law"
LAW_METHODS = ("bc-law", "bc-law+ppo")
LAW_ARGS = ("--methods", *LAW_METHODS, "--seeds", "0", "1", "2", "3", "4")
LAW_RESULTS = f"{LAW_DIR}/results.json"
LAW_PROVENANCE = f"{LAW_DIR}/provenance.json"
LAW_COST = "6-7 min per bc-law seed and 5-10 min per bc-law+ppo seed on one core, as measured"
measure_law = _rl_measure(
    f"python -m benchmarks.rl_comparison --out {LAW_DIR} {' '.join(LAW_ARGS)}", LAW_DIR, LAW_ARGS
)


def law_table(res: dict[str, Any]) -> str:
    """The law's-terms clones over their seeds: IQM [95 % bootstrap interval] of each
    score on the suite, the final model and (with an RL phase; BC alone's best checkpoint is
    the clone itself) the best checkpoint, and the expert's row."""
    cats = (
        ("nominal", "success_rate", ".2f"),
        ("nominal", "rms_error_median", ".3g"),
        ("reference", "success_rate", ".2f"),
        ("reference", "rms_error_median", ".3g"),
        ("plant", "success_rate", ".2f"),
        ("nominal", "torque_tv_per_s_median", ".3g"),
    )
    lines = [
        "| method | model | seeds | nominal success | nominal RMS e (rad) | reference success "
        "| reference RMS e (rad) | plant success | nominal torque TV (N m/s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def iqm_cell(values: list[float], spec: str) -> str:
        if len(values) < 2:
            return cell(values[0] if values else None, spec)
        lo, hi = iqm_ci(values)
        return f"{cell(iqm(values), spec)} [{cell(lo, spec)}, {cell(hi, spec)}]"

    for method, entry in res["methods"].items():
        jobs = entry["jobs"]
        finals = [j.get("suite_final") or j["suite"] for j in jobs]
        models = [("final", finals)]
        if any(j.get("suite_final") is not None and j["rl_env_steps"] > 0 for j in jobs):
            models.append(("best", [j["suite"] for j in jobs]))
        for name, suites in models:
            row = [iqm_cell([float(su[c][k]) for su in suites], spec) for c, k, spec in cats]
            lines.append(f"| {method} | {name} | {len(jobs)} | " + " | ".join(row) + " |")
    ref = res["expert"]["suite"]
    lines.append("| expert | - | - | " + " | ".join(cell(ref[c][k], spec) for c, k, spec in cats)
                 + " |")  # fmt: skip
    return "\n".join(lines)


# --- benchmarks/ppo_variants.py (the RL runs of docs/rl.md, minutes to an hour per table)
def _variants_measure(table: str) -> Callable[[Path], None]:
    def measure(root: Path) -> None:
        run_module("ppo_variants", "--table", table, "--root", str(root))

    measure.__name__ = f"measure_ppo_variants_{table}"
    return measure


def _variants_provenance(res: dict[str, Any]) -> dict[str, Any]:
    """The block's provenance: the latest job's, with the span of the jobs in the note."""
    jobs = list(res["jobs"].values())
    prov = dict(res["provenance"])
    prov["command"] = prov["command"].split(" --variants")[0]  # as it was run: the table
    what = f"{len(jobs)} run{'s' if len(jobs) > 1 else ''}"
    prov["note"] = span_note(what, [j["provenance"] for j in jobs])
    return prov


def _sr(cat: dict[str, Any]) -> str:
    return f"{cat['success_rate']:.2f}"


def _rms(cat: dict[str, Any]) -> str:
    v = cat["rms_error_median"]
    return "inf" if v == "inf" else num(float(v), 3)


def _missing_row(table: str, name: str, seed: int, ncols: int) -> str:
    cmd = f"python -m benchmarks.ppo_variants --table {table} --variants {name} --seeds {seed}"
    return f"| {seed} | not measured yet: `{cmd}` |" + " |" * (ncols - 2)


def _default_runs(table: str) -> Callable[[dict[str, Any]], str]:
    """Per seed: wall, env-steps/s, the best and the final checkpoint on suite v1 (under a
    row naming each variant if the table has several)."""

    def render(res: dict[str, Any]) -> str:
        lines = [
            "| seed | wall (s) | env-steps/s | model | nominal success | nominal RMS e (rad) "
            "| reference success | plant success |",
            "|---|---|---|---|---|---|---|---|",
        ]
        names = VARIANT_TABLES[table][0]
        for name in names:
            if len(names) > 1:  # a row naming the variant above its seeds
                lines.append(f"| **{VARIANTS[name].label}** |" + " |" * 7)
            for seed in VARIANTS[name].seeds:
                j = res["jobs"].get(f"{name}:{seed}")
                if j is None:
                    lines.append(_missing_row(table, name, seed, 8))
                    continue
                for model in ("best", "final"):
                    m = j[model]
                    if m is None:
                        continue
                    head = (f"| {seed} | {j['wall_s']:.0f} | {j['env_steps_per_s']:,.0f} "
                            if model == "best" else "| | | ")  # fmt: skip
                    at = j.get("best_env_steps")
                    label = f"best ({at / 1e6:.2f}M)" if model == "best" and at else model
                    lines.append(head + f"| {label} | {_sr(m['nominal'])} | {_rms(m['nominal'])} "
                                 f"| {_sr(m['reference'])} | {_sr(m['plant'])} |")  # fmt: skip
        if "expert" in res:
            e = res["expert"]["suite"]
            lines.append(f"| expert | | | | {_sr(e['nominal'])} | {_rms(e['nominal'])} | "
                         f"{_sr(e['reference'])} | {_sr(e['plant'])} |")  # fmt: skip
        return "\n".join(lines)

    return render


def _variants_table(table: str, title: str) -> Callable[[dict[str, Any]], str]:
    """One row per variant of ``table``: its seeds' best and final checkpoints (nominal
    success, RMS); ``title`` heads the first column."""
    return lambda res: _variants_rows(res, table, title)


def _variants_rows(res: dict[str, Any], table: str, title: str) -> str:
    lines = [
        f"| {title} | seeds | best: nominal success | best: nominal RMS (rad) | final: nominal "
        "success | final: nominal RMS (rad) |",
        "|---|---|---|---|---|---|",
    ]
    for name in VARIANT_TABLES[table][0]:
        v = VARIANTS[name]
        jobs = [res["jobs"].get(f"{name}:{s}") for s in v.seeds]
        seeds = " / ".join(str(s) for s in v.seeds)
        if any(j is None for j in jobs):
            cmd = f"python -m benchmarks.ppo_variants --table {table} --variants {name}"
            lines.append(f"| {v.label} | {seeds} | not measured yet: `{cmd}` | | | |")
            continue

        def cells(model: str, fn: Callable[[dict[str, Any]], str], jobs: Any = jobs) -> str:
            return " / ".join("-" if j[model] is None else fn(j[model]["nominal"]) for j in jobs)

        lines.append(f"| {v.label} | {seeds} | {cells('best', _sr)} | {cells('best', _rms)} | "
                     f"{cells('final', _sr)} | {cells('final', _rms)} |")  # fmt: skip
    return "\n".join(lines)


variants_table = _variants_table(
    "v2-prototypes", "variant (PendubotTrack-v2, one change to the entry of 2026-12-18)"
)


#: the success rate a final model must reach on the nominal suite, and on how many seeds of
#: five (docs/rl.md, "Stable learning")
_TARGET_SUCCESS, _TARGET_SEEDS = 0.9, 4


def _stable_cells(jobs: list[dict[str, Any]]) -> str:
    """A variant's cells of :func:`stable_table` from its measured jobs."""
    final = [j["final"] for j in jobs]
    sr = [m["nominal"]["success_rate"] for m in final]
    lo, hi = iqm_ci(sr)
    rms = sorted(float(m["nominal"]["rms_error_median"]) for m in final)
    ref = iqm([m["reference"]["success_rate"] for m in final])
    plant = iqm([m["plant"]["success_rate"] for m in final])
    best = " / ".join("-" if j["best"] is None else _sr(j["best"]["nominal"]) for j in jobs)
    hits = sum(v >= _TARGET_SUCCESS for v in sr)
    return (f"{' / '.join(f'{v:.2f}' for v in sr)} | **{hits}** of {len(sr)} | "
            f"{iqm(sr):.2f} [{lo:.2f}, {hi:.2f}] | {num(rms[len(rms) // 2], 3)} | "
            f"{ref:.2f} | {plant:.2f} | {best} |")  # fmt: skip


def stable_table(res: dict[str, Any]) -> str:
    """The stability study, one row per variant of table ``v2-stable``: the final model's
    nominal success per seed, the seeds at >= 0.9, its IQM with a 95 % bootstrap interval
    over the seeds, the median over seeds of the nominal RMS, the IQMs of the reference and
    plant success, and the best checkpoints' nominal success for comparison."""
    lines = [
        "| variant (on the v2 entry) | seeds | final: nominal success per seed | final: seeds "
        f">= {_TARGET_SUCCESS} | final: nominal success IQM [95 % CI] | final: nominal RMS "
        "(rad), median | final: reference success IQM | final: plant success IQM | best: "
        "nominal success per seed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in VARIANT_TABLES["v2-stable"][0]:
        v = VARIANTS[name]
        seeds = [s for s in v.seeds if f"{name}:{s}" in res["jobs"]]
        if not seeds:
            cmd = f"python -m benchmarks.ppo_variants --table v2-stable --variants {name}"
            lines.append(f"| {v.label} | - | not measured yet: `{cmd}` |" + " |" * 6)
            continue
        jobs = [res["jobs"][f"{name}:{s}"] for s in seeds]
        shown = " / ".join(str(s) for s in seeds)
        lines.append(f"| {v.label} | {shown} | {_stable_cells(jobs)}")
    return "\n".join(lines)


def bc_finetune_table(res: dict[str, Any]) -> str:
    """PPO fine-tuning of the seed-0 clone, one row per variant: the held-out RMS at the
    clone, half-way and at the end, and the best and final checkpoints on suite v1."""
    lines = [
        "| variant | held-out RMS (rad): clone / half-way / end | best: nominal success / RMS, "
        "reference, plant | final: nominal success / RMS, reference, plant |",
        "|---|---|---|---|",
    ]

    def score(m: dict[str, Any] | None) -> str:
        if m is None:
            return "-"
        return (f"{_sr(m['nominal'])} / {_rms(m['nominal'])}, {_sr(m['reference'])}, "
                f"{_sr(m['plant'])}")  # fmt: skip

    def held(v: Any) -> str:
        return "falls" if v == "inf" or not math.isfinite(float(v)) else num(float(v), 2)

    for name in VARIANT_TABLES["bc-finetune"][0]:
        v = VARIANTS[name]
        j = res["jobs"].get(f"{name}:{v.seeds[0]}")
        if j is None:
            cmd = f"python -m benchmarks.ppo_variants --table bc-finetune --variants {name}"
            lines.append(f"| {v.label} | not measured yet: `{cmd}` | | |")
            continue
        curve = j.get("heldout_rms") or []
        pts = [curve[0], curve[len(curve) // 2], curve[-1]] if curve else []
        lines.append(f"| {v.label} | {' / '.join(held(r) for _, r in pts)} | {score(j['best'])} "
                     f"| {score(j['final'])} |")  # fmt: skip
    return "\n".join(lines)


def algo_speed(res: dict[str, Any]) -> str:
    """Env-steps/s of each algorithm on v1 (short runs; between the first and last
    evaluation, the last one included)."""
    lines = ["| algorithm | envs | env-steps | env-steps/s (between the first and the last "
             "evaluation) | env-steps/s (whole training) |", "|---|---|---|---|---|"]  # fmt: skip
    for name in VARIANT_TABLES["algo-speed"][0]:
        v = VARIANTS[name]
        j = res["jobs"].get(f"{name}:{v.seeds[0]}")
        if j is None:
            lines.append(f"| {v.label} | {v.n_envs} | not measured yet | | |")
            continue
        span = j.get("eval_span_env_steps_per_s")
        lines.append(f"| {v.label} | {v.n_envs} | {j['env_steps']} | "
                     f"{'-' if span is None else f'{span:,.0f}'} | "
                     f"{j['env_steps_per_s']:,.0f} |")  # fmt: skip
    return "\n".join(lines)


def _variants_slow(table: str, render: Callable[[dict[str, Any]], str]) -> SlowTable:
    return SlowTable(results_file(table), render, _variants_measure(table),
                     pending=VARIANT_TABLES[table][1],
                     provenance_of=_variants_provenance,
                     is_measured=lambda res: bool(res.get("jobs")))  # fmt: skip


# --- benchmarks/tune_study.py (pendubot tune's run of docs/rl.md, 8 min on 2026-12-21)
TUNE_RESULTS = "benchmarks/results/tune/ppo.json"
TUNE_COST = "about 10 min: 8 trials of up to 1M env-steps, then two runs of 3M"


def measure_tune(root: Path) -> None:
    run_module("tune_study", "--root", str(root))


def _g(v: Any, sig: int = 2) -> str:
    return num(float(v), sig) if isinstance(v, int | float) else str(v)


def tune_trials(res: dict[str, Any]) -> str:
    """One row per trial of the study: its state, its best held-out evaluation, its
    sampled hyperparameters and its wall time."""
    study = res["study"]
    lines = [
        "| trial | state | evaluations | best held-out eval: success, RMS (rad), return, at "
        "env-steps | lr | n_steps | minibatches | epochs | GAE | clip | ent_coef | log_std_init "
        "| width | gamma | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in study["trials"]:
        ev, p = t["best_eval"] or {}, t["params"]
        rms = ev.get("rms_error_median")
        at = ev.get("env_steps")
        best = ("-" if not ev else f"{ev['success_rate']:.2f}, {_rms({'rms_error_median': rms})}"
                f", {float(ev['mean_return']):.0f}, {at / 1e6:.2f}M")  # fmt: skip
        num = f"**{t['number']}**" if t["number"] == study["best_trial"] else str(t["number"])
        lines.append(
            f"| {num} | {t['state']} | {t['evals']} | {best} | {_g(p['learning_rate'])} | "
            f"{p['n_steps']} | {p['minibatches']} | {p['n_epochs']} | {p['gae_lambda']} | "
            f"{p['clip_range']} | {_g(p['ent_coef'])} | {float(p['log_std_init']):.2f} | "
            f"{p['width']} | {p['gamma']} | {float(t['wall_time'] or 0):.0f} |"
        )
    return "\n".join(lines)


def tuned_vs_default(res: dict[str, Any]) -> str:
    """The default entry and the study's best trial, each trained at the entry's budget:
    the best and the final checkpoint on suite v1."""
    lines = [
        "| hyperparameters | env-steps | train wall (s) | env-steps/s | model | nominal success "
        "| nominal RMS (rad) | reference success | reference RMS | plant success | plant RMS |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    labels = {"default": "default (`ppo.yml` at the study's commit)",
              "tuned": f"the study's best (trial {res['study']['best_trial']})"}  # fmt: skip
    for name in ("default", "tuned"):
        j = res["jobs"].get(name)
        if j is None:
            lines.append(f"| {labels[name]} | not measured yet: `python -m "
                         "benchmarks.tune_study` |" + " |" * 9)  # fmt: skip
            continue
        for model in ("best", "final"):
            m = j[model]
            if m is None:
                continue
            at = j.get("best_env_steps")
            head = "| | | | "
            if model == "best":
                head = (f"| {labels[name]} | {j['env_steps'] / 1e6:.2f}M | "
                        f"{j['train_wall_s']:.0f} | {j['env_steps_per_s']:,.0f} ")  # fmt: skip
            label = f"best ({at / 1e6:.2f}M)" if model == "best" and at else model
            lines.append(head + f"| {label} | {_sr(m['nominal'])} | {_rms(m['nominal'])} | "
                         f"{_sr(m['reference'])} | {_rms(m['reference'])} | {_sr(m['plant'])} "
                         f"| {_rms(m['plant'])} |")  # fmt: skip
    return "\n".join(lines)


def _tune_provenance(res: dict[str, Any]) -> dict[str, Any]:
    """The study's provenance, with the stages' dates and commits in the note."""
    stages = [res["study"]["provenance"]] + [j["provenance"] for j in res["jobs"].values()]
    prov = dict(res["study"]["provenance"])
    prov["note"] = span_note(f"the study and {len(res['jobs'])} training run(s)", stages)
    return prov


def _tune_slow(render: Callable[[dict[str, Any]], str]) -> SlowTable:
    return SlowTable(TUNE_RESULTS, render, measure_tune, pending=TUNE_COST,
                     provenance_of=_tune_provenance,
                     is_measured=lambda res: "study" in res)  # fmt: skip


# --- benchmarks/bench_residual.py --speed (about 1 min)
RESIDUAL_SPEED_RESULTS = "benchmarks/results/bench_residual/speed.json"
measure_residual_speed = script_measure("bench_residual", ("--speed",), RESIDUAL_SPEED_RESULTS)

# --- benchmarks/training_survival.py on the standard grid (seconds; it reads the runs'
# monitor.csv, which only the machine that trained them holds)
SURVIVAL_RESULTS = "benchmarks/results/training_survival/standard.json"
SURVIVAL_ARGS = ("--sweep", "benchmarks/results/sweep/standard", "--bin", "250000",
                 "--until", "1000000")  # fmt: skip
measure_survival = script_measure("training_survival", SURVIVAL_ARGS, SURVIVAL_RESULTS)

# --- benchmarks/bc_plateau.py (about 15 min on one core): the clone's ablations
BC_PLATEAU_RESULTS = "benchmarks/results/bc_plateau/results.json"
measure_bc_plateau = json_script_measure("bc_plateau", (), BC_PLATEAU_RESULTS)


# --- benchmarks/bc_plateau.py --study dagger (about 50 min on one core): one DAgger round
BC_DAGGER_RESULTS = "benchmarks/results/bc_plateau/dagger.json"
measure_bc_dagger = json_script_measure("bc_plateau", ("--study", "dagger"), BC_DAGGER_RESULTS)


def bc_plateau_table(res: dict[str, Any]) -> str:
    """The clone's ablations, per arm (benchmarks/bc_plateau.py's own table)."""
    from benchmarks.bc_plateau import table

    return "\n".join(table(res["rows"], res["expert"]))


#: name -> the function returning the table
TABLES: dict[str, Callable[[], str]] = {
    "rl-returns-v1": rl_returns_v1,
    "rl-returns-v2": rl_returns_v2,
}

SLOW_TABLES: dict[str, SlowTable] = {
    "rl-comparison": SlowTable(RL_RESULTS, rl_table, measure_rl, RL_PROVENANCE),
    "rl-ppo-seeds": SlowTable(RL_RESULTS, rl_ppo_seeds, measure_rl, RL_PROVENANCE),
    "rl-bcppo-seeds": SlowTable(RL_RESULTS, rl_seeds("bc+ppo"), measure_rl, RL_PROVENANCE),
    "rl-residual-seeds": SlowTable(RL_RESULTS, rl_seeds("residual"), measure_rl, RL_PROVENANCE),
    "rl-comparison-v0": SlowTable(RL_V0_RESULTS, rl_table, measure_rl_v0, RL_V0_PROVENANCE),
    "rl-law": SlowTable(LAW_RESULTS, law_table, measure_law, LAW_PROVENANCE, pending=LAW_COST),
    "rl-law-seeds": SlowTable(
        LAW_RESULTS, rl_seeds("bc-law"), measure_law, LAW_PROVENANCE, pending=LAW_COST
    ),
    "rl-v1-default": _variants_slow("v1-default", _default_runs("v1-default")),
    "rl-v1-lin6": _variants_slow("v1-lin6", _default_runs("v1-lin6")),
    "rl-v2-prototypes": _variants_slow("v2-prototypes", variants_table),
    "rl-v2-lin6": _variants_slow("v2-lin6", _default_runs("v2-lin6")),
    "rl-v2-tuned": _variants_slow("v2-tuned", _default_runs("v2-tuned")),
    "rl-v2-history": _variants_slow(
        "v2-history", _variants_table("v2-history", "observation history (PendubotTrack-v2)")
    ),
    "rl-v2-stable": _variants_slow("v2-stable", stable_table),
    "rl-v2-stable-seeds": _variants_slow("v2-stable", _default_runs("v2-stable")),
    "rl-algo-speed": _variants_slow("algo-speed", algo_speed),
    "rl-bc-finetune": _variants_slow("bc-finetune", bc_finetune_table),
    "rl-residual-speed": SlowTable(
        RESIDUAL_SPEED_RESULTS, script_table, measure_residual_speed, pending="about 1 min"
    ),
    "rl-survival": SlowTable(
        SURVIVAL_RESULTS,
        script_table,
        measure_survival,
        pending="seconds, where the standard grid's runs (their monitor.csv) are on disk",
    ),
    "rl-bc-plateau": SlowTable(
        BC_PLATEAU_RESULTS, bc_plateau_table, measure_bc_plateau, pending="about 15 min on one core"
    ),
    "rl-bc-dagger": SlowTable(
        BC_DAGGER_RESULTS, bc_plateau_table, measure_bc_dagger, pending="about 50 min on one core"
    ),
    "rl-tune-trials": _tune_slow(tune_trials),
    "rl-tuned-vs-default": _tune_slow(tuned_vs_default),
}
