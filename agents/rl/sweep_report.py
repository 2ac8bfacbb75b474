"""``pendubot sweep --report DIR``: the statistics of a sweep's results (``docs/sweep.md``).

The methods are those of Agarwal et al., "Deep RL at the edge of the statistical precipice"
(NeurIPS 2021), as its library ``rliable`` implements them, re-implemented here in numpy
(rliable needs ``arch``, ``statsmodels``, ``pandas`` and ``seaborn`` for what is a few lines
of resampling):

* :func:`iqm`, the interquartile mean: the mean of the middle 50 % of all runs' scores
  (``scipy.stats.trim_mean(scores, 0.25, axis=None)``, rliable's ``aggregate_iqm``);
* :func:`interval_estimate`, a point estimate with a 95 % percentile confidence interval
  from a stratified bootstrap: each task's runs resampled with replacement, ``reps`` times
  (rliable's ``get_interval_estimates`` with ``StratifiedBootstrap``, 50,000 reps);
* :func:`probability_of_improvement`, ``P(X > Y)`` of a run of algorithm X against one of
  Y (ties count a half), averaged over tasks, with a CI from resampling both algorithms'
  runs independently (rliable's ``probability_of_improvement`` with
  ``StratifiedIndependentBootstrap``).

Scores are arrays ``(runs, tasks)``; here one task, the held-out evaluation starts of
``pendubot train``, and one run per seed. Each metric is reported at the final model and at
the best checkpoint (``best_model.zip``): the success rate and the mean return (higher is
better) and the median steady-state RMS error (lower is better; a run that reached no
steady state counts as infinite).

:func:`write_report` writes ``DIR/report/``: ``report.md``, ``scores.csv`` (IQM and CIs),
``improvement.csv`` (probability of improvement over the reference algorithm, PPO) and
``curves.png`` (learning curves: IQM over seeds with 95 % CI bands).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from agents.outputs import OutputDir, UsageError
from agents.rl.sweep import GRID_FILE, RESULT_FILE, grid_jobs, read_results

__all__ = [
    "METRICS",
    "REFERENCE",
    "collect",
    "interval_estimate",
    "iqm",
    "probability_of_improvement",
    "score_table",
    "write_report",
]

#: (key in an evaluation record, label, higher is better)
METRICS: tuple[tuple[str, str, bool], ...] = (
    ("success_rate", "success rate", True),
    ("mean_return", "mean return", True),
    ("rms_error_median", "median RMS error, rad", False),
)
#: The algorithm the others are compared with.
REFERENCE = "ppo"
CHECKPOINTS = ("final", "best")


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean of all entries of ``scores`` (``trim_mean(..., 0.25)``)."""
    return float(stats.trim_mean(np.asarray(scores, float), proportiontocut=0.25, axis=None))


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    """:func:`iqm` of each row of ``samples`` (reps, n)."""
    return np.asarray(stats.trim_mean(samples, proportiontocut=0.25, axis=1), float)


def _resample(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """``reps`` stratified bootstrap samples (reps, runs, tasks): each task's runs drawn
    with replacement, independently of the other tasks'."""
    runs, tasks = scores.shape
    idx = rng.integers(0, runs, size=(reps, runs, tasks))
    return np.take_along_axis(np.broadcast_to(scores, (reps, runs, tasks)), idx, axis=1)


def _percentiles(boot: np.ndarray, size: float) -> tuple[float, float]:
    """The percentile interval; with infinities (an RMS without steady state) the nearest
    order statistics, so that no ``inf - inf`` is interpolated."""
    lo, hi = 50.0 * (1.0 - size), 50.0 * (1.0 + size)
    finite = bool(np.all(np.isfinite(boot)))
    a, b = np.percentile(boot, [lo, hi], method="linear" if finite else "inverted_cdf")
    return float(a), float(b)


def interval_estimate(
    scores: np.ndarray,
    *,
    reps: int = 50_000,
    size: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(IQM, CI low, CI high)`` of ``scores`` (runs, tasks): a stratified bootstrap."""
    x = np.asarray(scores, float)
    x = x[:, None] if x.ndim == 1 else x
    if x.shape[0] == 0:
        return math.nan, math.nan, math.nan
    boot = _iqm_rows(_resample(x, reps, np.random.default_rng(seed)).reshape(reps, -1))
    return (iqm(x), *_percentiles(boot, size))


def _poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 per bootstrap sample, averaged over tasks.

    ``x`` (reps, n, tasks), ``y`` (reps, m, tasks)."""
    gt = (x[:, :, None, :] > y[:, None, :, :]).mean(axis=(1, 2))
    eq = (x[:, :, None, :] == y[:, None, :, :]).mean(axis=(1, 2))
    return np.asarray((gt + 0.5 * eq).mean(axis=-1), float)


def probability_of_improvement(
    x: np.ndarray,
    y: np.ndarray,
    *,
    reps: int = 50_000,
    size: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(P(X > Y), CI low, CI high)`` for scores ``x`` (n, tasks) and ``y`` (m, tasks),
    higher better; the CI resamples both independently, task by task."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    x, y = (x[:, None] if x.ndim == 1 else x), (y[:, None] if y.ndim == 1 else y)
    if x.shape[0] == 0 or y.shape[0] == 0:
        return math.nan, math.nan, math.nan
    point = float(_poi(x[None], y[None])[0])
    rng = np.random.default_rng(seed)
    chunks = [
        _poi(_resample(x, n, rng), _resample(y, n, rng))
        for n in [10_000] * (reps // 10_000) + ([reps % 10_000] if reps % 10_000 else [])
    ]
    return (point, *_percentiles(np.concatenate(chunks), size))


# ------------------------------------------------------------------------------ the results
def _value(rec: Mapping[str, Any] | None, key: str) -> float:
    """A metric of an evaluation record; a missing or null value is infinite RMS or NaN."""
    v = None if rec is None else rec.get(key)
    if v is None:
        return math.inf if key == "rms_error_median" else math.nan
    return float(v)


def collect(sweep_dir: Path) -> tuple[dict[str, list[dict[str, Any]]], list[dict[str, Any]]]:
    """The complete results of ``sweep_dir`` by algorithm (in the grid's order) and the
    jobs that are not complete (failed, or without a result yet)."""
    sweep_dir = Path(sweep_dir)
    grid = read_grid(sweep_dir)
    jobs = grid_jobs(grid)
    by_algo: dict[str, list[dict[str, Any]]] = {a: [] for a in jobs}
    missing: list[dict[str, Any]] = []
    for algo, seeds in jobs.items():
        for seed in seeds:
            res = read_results(sweep_dir / algo / f"s{seed}")
            if res is not None and res.get("status") == "complete":
                by_algo[algo].append(res)
            else:
                status = "not run yet" if res is None else str(res.get("status"))
                missing.append(
                    {
                        "algo": algo,
                        "seed": seed,
                        "status": status,
                        "error": (res or {}).get("error", ""),
                    }
                )
    return by_algo, missing


def read_grid(sweep_dir: Path) -> dict[str, Any]:
    """``DIR/sweep.json`` (:class:`~agents.outputs.UsageError` if ``DIR`` is not a sweep)."""
    import json

    path = Path(sweep_dir) / GRID_FILE
    try:
        grid = json.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"--report {sweep_dir}: no {GRID_FILE}, not a sweep directory") from None
    except (OSError, ValueError) as err:
        raise UsageError(f"--report {sweep_dir}: unreadable {GRID_FILE}: {err}") from None
    if not isinstance(grid, dict) or not {"algos", "seeds"} <= set(grid):
        raise UsageError(f"--report {sweep_dir}: {GRID_FILE} has no algos and seeds")
    return grid


def _scores(
    results: Sequence[Mapping[str, Any]], checkpoint: str, key: str, up: bool
) -> np.ndarray:
    """(runs, 1) scores, sign-flipped for lower-is-better metrics (higher is better)."""
    v = np.array([_value(r.get(checkpoint), key) for r in results], float)
    return (v if up else -v)[:, None]


def score_table(
    by_algo: Mapping[str, Sequence[Mapping[str, Any]]], *, reps: int = 50_000
) -> list[dict[str, Any]]:
    """One row per (algorithm, checkpoint, metric): runs, IQM and its 95 % CI."""
    rows = []
    for algo, results in by_algo.items():
        for checkpoint in CHECKPOINTS:
            for key, label, up in METRICS:
                s = _scores(results, checkpoint, key, up)
                s = s[~np.isnan(s[:, 0])]
                point, lo, hi = interval_estimate(s, reps=reps)
                if not up:  # back to the metric's own sign: the interval turns round
                    point, lo, hi = -point, -hi, -lo
                rows.append(
                    {
                        "algo": algo,
                        "checkpoint": checkpoint,
                        "metric": key,
                        "label": label,
                        "runs": len(s),
                        "iqm": point,
                        "ci_low": lo,
                        "ci_high": hi,
                    }
                )
    return rows


def improvement_table(
    by_algo: Mapping[str, Sequence[Mapping[str, Any]]], *, reps: int = 50_000
) -> list[dict[str, Any]]:
    """P(algorithm > PPO) per (algorithm, checkpoint, metric), with its 95 % CI."""
    if REFERENCE not in by_algo:
        return []
    rows = []
    for algo, results in by_algo.items():
        if algo == REFERENCE:
            continue
        for checkpoint in CHECKPOINTS:
            for key, label, up in METRICS:
                x = _scores(results, checkpoint, key, up)
                y = _scores(by_algo[REFERENCE], checkpoint, key, up)
                x, y = x[~np.isnan(x[:, 0])], y[~np.isnan(y[:, 0])]
                p, lo, hi = probability_of_improvement(x, y, reps=reps)
                rows.append(
                    {
                        "algo": algo,
                        "reference": REFERENCE,
                        "checkpoint": checkpoint,
                        "metric": key,
                        "label": label,
                        "poi": p,
                        "ci_low": lo,
                        "ci_high": hi,
                    }
                )
    return rows


# ------------------------------------------------------------------------------ the curves
def curve_bands(
    results: Sequence[Mapping[str, Any]], key: str, *, reps: int = 2_000
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(env_steps, IQM, CI low, CI high)`` of ``key`` over the runs' learning curves,
    each run interpolated at the evaluations of the first run up to the shortest run."""
    curves = [r["curve"] for r in results if r.get("curve")]
    if not curves:
        empty = np.zeros(0)
        return empty, empty, empty, empty
    end = min(c[-1]["env_steps"] for c in curves)
    grid = np.array(sorted({float(rec["env_steps"]) for rec in curves[0]} | {float(end)}))
    grid = grid[grid <= end]
    runs = np.stack(
        [
            np.interp(grid, [float(r["env_steps"]) for r in c], [_value(r, key) for r in c])
            for c in curves
        ]
    )
    est = np.array([interval_estimate(runs[:, i], reps=reps) for i in range(len(grid))])
    return grid, est[:, 0], est[:, 1], est[:, 2]


def _plot_curves(by_algo: Mapping[str, Sequence[Mapping[str, Any]]]) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, (key, label) in zip(
        axes, [("success_rate", "success rate"), ("mean_return", "mean return")], strict=True
    ):
        for algo, results in by_algo.items():
            x, mid, lo, hi = curve_bands(results, key)
            if len(x) == 0:
                continue
            (line,) = ax.plot(x, mid, label=f"{algo} (n={len(results)})")
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.25, linewidth=0)
        ax.set_xlabel("env-steps")
        ax.set_ylabel(f"{label} (IQM, 95 % CI)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best")
    fig.suptitle("Held-out evaluations over training: IQM over seeds, stratified bootstrap CI")
    return fig


# ------------------------------------------------------------------------------ the report
def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "n/a")
    return f"{v:.4g}"


def _markdown(
    grid: Mapping[str, Any],
    scores: Sequence[Mapping[str, Any]],
    poi: Sequence[Mapping[str, Any]],
    missing: Sequence[Mapping[str, Any]],
) -> str:
    budget = grid.get("budget", {})
    lines = [
        "# Sweep report",
        "",
        f"Grid: algorithms {', '.join(grid['algos'])}; seeds {grid['seeds']}; env "
        f"{grid.get('env_id')}; budget {budget.get('kind')} {budget.get('value') or ''}".rstrip()
        + ".",
        "",
        "Interquartile mean (IQM) over seeds with a 95 % stratified-bootstrap confidence "
        "interval (50,000 resamples), on the held-out evaluation starts, for the final model "
        "and the best checkpoint.",
        "",
        "| algorithm | checkpoint | metric | runs | IQM | 95 % CI |",
        "|---|---|---|---:|---:|---|",
    ]
    for r in scores:
        ci = f"[{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]"
        lines.append(
            f"| {r['algo']} | {r['checkpoint']} | {r['label']} | {r['runs']} | "
            f"{_fmt(r['iqm'])} | {ci} |"
        )
    if poi:
        lines += [
            "",
            f"Probability of improvement over {REFERENCE}: P(a run of the algorithm "
            f"scores better than a run of {REFERENCE}), ties a half.",
            "",
            "| algorithm | checkpoint | metric | P(better) | 95 % CI |",
            "|---|---|---|---:|---|",
        ]
        lines += [
            f"| {r['algo']} | {r['checkpoint']} | {r['label']} | {_fmt(r['poi'])} | "
            f"[{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}] |"
            for r in poi
        ]
    if missing:
        lines += ["", "Jobs without a complete result (not in the statistics):", ""]
        lines += [
            f"- {m['algo']} s{m['seed']}: {m['status']}"
            + (f" ({m['error']})" if m.get("error") else "")
            for m in missing
        ]
    lines += ["", "Learning curves: `curves.png`; the numbers: `scores.csv`, `improvement.csv`."]
    return "\n".join(lines) + "\n"


def write_report(
    sweep_dir: Path, *, reps: int = 50_000, log: Callable[[str], None] | None = None
) -> Path:
    """Write ``sweep_dir/report/`` (see the module docstring); return its path."""
    sweep_dir = Path(sweep_dir)
    grid = read_grid(sweep_dir)
    by_algo, missing = collect(sweep_dir)
    if not any(by_algo.values()):
        raise UsageError(f"--report {sweep_dir}: no job has a complete {RESULT_FILE} yet")
    scores = score_table(by_algo, reps=reps)
    poi = improvement_table(by_algo, reps=reps)
    out = OutputDir(sweep_dir / "report", command="sweep --report", overwrite=True)
    text = _markdown(grid, scores, poi, missing)
    with out:
        out.write_text("report.md", text)
        out.write_csv(
            "scores.csv",
            scores,
            ["algo", "checkpoint", "metric", "runs", "iqm", "ci_low", "ci_high"],
        )
        out.write_csv(
            "improvement.csv",
            poi,
            ["algo", "reference", "checkpoint", "metric", "poi", "ci_low", "ci_high"],
        )
        out.savefig("curves.png", _plot_curves(by_algo))
    if log is not None:
        log(text)
    return out.path
