"""``pendubot sweep --report DIR [DIR ...]``: the statistics of sweeps' results (``docs/sweep.md``).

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

Scores are arrays ``(runs, tasks)``; here one task and one run per seed. What is scored
(:class:`Score`, one row of ``scores.csv`` per arm and score):

* ``held-out``: the final model and the best checkpoint (``best_model.zip``) on the held-out
  evaluation starts of ``pendubot train``: the success rate and the mean return (higher is
  better) and the median steady-state RMS error (lower is better; a run that reached no
  steady state counts as infinite);
* ``suite``: both models on the benchmark suite (each result's ``suite`` entry): the success
  rate on its ``nominal``, ``reference`` and ``plant`` categories and the nominal median RMS
  error. A result without it (written before the suite was scored) is missing from these
  rows, which say so;
* ``equal env-steps`` and ``equal wall-clock``: the held-out scores read from each run's
  learning curve, the last evaluation at or before a point (:func:`curve_at`): by default
  the smallest final env-steps of any run and the smallest training wall time of any run
  (:func:`equal_points`). A run that ended before the point is not at that budget and is
  left out of those rows.

An *arm* (:class:`Arm`) is one algorithm of one sweep directory, labelled ``algo`` or, with
several directories, ``algo (DIRNAME)``; the probability of improvement is over the first
directory's ``ppo``. The expert's scores on the same suite are a reference row
(:func:`expert_scores`, deterministic: not bootstrapped), cached in the report directory.

:func:`write_report` writes the report directory (default ``DIR/report/``): ``report.md``,
``scores.csv`` (IQM and CIs), ``improvement.csv`` (probability of improvement over PPO),
``curves.png`` (learning curves against env-steps and wall-clock: IQM over seeds with 95 % CI
bands), ``report.json`` (the numbers of ``report.md`` with the digest of the results they
are of, :func:`inputs_digest`) and ``expert.json`` (the expert's cached scores).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

import pendubot_env
from agents.outputs import OutputDir, UsageError, dumps_json, lock_holder
from agents.rl.sweep import GRID_FILE, RESULT_FILE, checkpoint_steps, grid_jobs, read_results

__all__ = [
    "CHECKPOINTS",
    "EXPERT_FILE",
    "METRICS",
    "REFERENCE",
    "REPORT_FILE",
    "SUITE_METRICS",
    "Arm",
    "Score",
    "budget_table",
    "build_report",
    "collect",
    "collect_arms",
    "curve_at",
    "equal_points",
    "expert_scores",
    "improvement_table",
    "inputs_digest",
    "interval_estimate",
    "iqm",
    "is_current",
    "main_table",
    "missing_summary",
    "plot_curves",
    "probability_of_improvement",
    "render_markdown",
    "report_dir",
    "score_table",
    "write_report",
]

#: (key in an evaluation record, label, higher is better)
METRICS: tuple[tuple[str, str, bool], ...] = (
    ("success_rate", "success rate", True),
    ("mean_return", "mean return", True),
    ("rms_error_median", "median RMS error, rad", False),
)
#: (category of the benchmark suite, key of its metrics, label, higher is better)
SUITE_METRICS: tuple[tuple[str, str, str, bool], ...] = (
    ("nominal", "success_rate", "nominal success", True),
    ("reference", "success_rate", "reference success", True),
    ("plant", "success_rate", "plant success", True),
    ("nominal", "rms_error_median", "nominal median RMS error, rad", False),
)
#: The algorithm the others are compared with (the first directory's).
REFERENCE = "ppo"
CHECKPOINTS = ("final", "best")
#: The report's numbers (what ``report.md`` and the docs' table are rendered from).
REPORT_FILE = "report.json"
#: The expert's scores on the suite, cached in the report directory.
EXPERT_FILE = "expert.json"
#: The settings of a report by default (those a committed report must have).
DEFAULT_SETTINGS: dict[str, Any] = {
    "reps": 50_000,
    "at_steps": None,
    "at_minutes": None,
    "expert": True,
}
#: Bootstrap resamples of the learning curves' bands (per evaluation point).
CURVE_REPS = 2_000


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


def read_grid(sweep_dir: Path) -> dict[str, Any]:
    """``DIR/sweep.json`` (:class:`~agents.outputs.UsageError` if ``DIR`` is not a sweep)."""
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


def _pending_job(run_dir: Path) -> dict[str, Any]:
    """The state of a job without a result: ``in progress`` (a live run holds its lock),
    ``interrupted`` (a checkpoint, no live run) or ``not run yet``, and the RL env-steps of
    its checkpoint (``checkpoint_steps``, None without one)."""
    steps = checkpoint_steps(run_dir)
    if lock_holder(run_dir) is not None:
        status = "in progress"
    else:
        status = "not run yet" if steps is None else "interrupted"
    return {"status": status, "checkpoint_steps": steps}


def collect(sweep_dir: Path) -> tuple[dict[str, list[dict[str, Any]]], list[dict[str, Any]]]:
    """The complete results of ``sweep_dir`` by algorithm (in the grid's order) and the
    jobs that are not complete (failed; without a result: in progress, interrupted at a
    checkpoint, or not run yet, :func:`_pending_job`)."""
    sweep_dir = Path(sweep_dir)
    jobs = grid_jobs(read_grid(sweep_dir))
    by_algo: dict[str, list[dict[str, Any]]] = {a: [] for a in jobs}
    missing: list[dict[str, Any]] = []
    for algo, seeds in jobs.items():
        for seed in seeds:
            run_dir = sweep_dir / algo / f"s{seed}"
            res = read_results(run_dir)
            if res is not None and res.get("status") == "complete":
                by_algo[algo].append(res)
                continue
            state = (
                _pending_job(run_dir)
                if res is None
                else {"status": str(res.get("status")), "checkpoint_steps": None}
            )
            missing.append(
                {"algo": algo, "seed": seed, **state, "error": (res or {}).get("error", "")}
            )
    return by_algo, missing


@dataclass
class Arm:
    """One algorithm of one sweep directory: its label in the report (``algo``, or
    ``algo (DIRNAME)`` when the report has several directories), the directory, its complete
    results and the number of its jobs in the grid."""

    label: str
    algo: str
    source: Path
    results: list[dict[str, Any]] = field(default_factory=list)
    jobs: int = 0


def _check_dirs(dirs: Sequence[Path]) -> list[Path]:
    """The sweep directories, each once, with names that tell them apart."""
    paths = [Path(d) for d in dirs]
    if not paths:
        raise UsageError("--report needs at least one sweep directory")
    seen: dict[Path, Path] = {}
    for p in paths:
        if p.resolve() in seen:
            raise UsageError(f"--report: {p} is given twice")
        seen[p.resolve()] = p
    names = [p.resolve().name for p in paths]
    if len(paths) > 1 and len(set(names)) < len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise UsageError(
            f"--report: several directories named {', '.join(dup)}: the labels "
            "'algo (DIRNAME)' would not tell them apart"
        )
    for p in paths:
        read_grid(p)
    return paths


def collect_arms(
    dirs: Sequence[Path],
) -> tuple[list[Arm], list[dict[str, Any]], list[dict[str, Any]]]:
    """The arms of the sweep directories ``dirs`` (in order; the grid's order inside each),
    the jobs without a complete result (with ``source`` and ``label``), and a summary of
    each grid (name, algorithms, seeds, env, budget, jobs, complete)."""
    paths = _check_dirs(dirs)
    several = len(paths) > 1
    arms: list[Arm] = []
    missing: list[dict[str, Any]] = []
    grids: list[dict[str, Any]] = []
    for d in paths:
        name = d.resolve().name
        grid = read_grid(d)
        jobs = grid_jobs(grid)
        by_algo, lost = collect(d)
        for algo, results in by_algo.items():
            label = f"{algo} ({name})" if several else algo
            arms.append(Arm(label, algo, d, results, len(jobs[algo])))
        missing += [
            {**m, "source": name, "label": f"{m['algo']} ({name})" if several else m["algo"]}
            for m in lost
        ]
        grids.append(
            {
                "name": name,
                "algos": list(jobs),
                "seeds": sorted({s for seeds in jobs.values() for s in seeds}),
                "env_id": grid.get("env_id"),
                "budget": grid.get("budget", {}),
                "jobs": sum(len(s) for s in jobs.values()),
                "complete": sum(len(r) for r in by_algo.values()),
            }
        )
    return arms, missing, grids


# ---------------------------------------------------------------------------- the scores
@dataclass(frozen=True)
class Score:
    """One score of a run, a row of the report per arm: ``section`` (``held-out``,
    ``suite``, ``equal env-steps``, ``equal wall-clock``), ``checkpoint`` (``final``,
    ``best``, ``at_steps``, ``at_minutes``), ``metric`` (its key in ``scores.csv``), whether
    higher is better, and ``get``: a result's value (NaN: the run has none, it is left out;
    infinity: an RMS without steady state, the worst value)."""

    section: str
    checkpoint: str
    metric: str
    label: str
    up: bool
    get: Callable[[Mapping[str, Any]], float]
    at: float | None = None


def _held_out(checkpoint: str, key: str) -> Callable[[Mapping[str, Any]], float]:
    return lambda r: _value(r.get(checkpoint), key)


def _suite_value(result: Mapping[str, Any], checkpoint: str, category: str, key: str) -> float:
    """A metric of a result's ``suite`` entry (NaN if the result has none)."""
    suite = result.get("suite")
    scores = suite.get(checkpoint) if isinstance(suite, Mapping) else None
    rec = scores.get(category) if isinstance(scores, Mapping) else None
    if not isinstance(rec, Mapping) or key not in rec:
        return math.nan
    return _value(rec, key)


def _suite(checkpoint: str, category: str, key: str) -> Callable[[Mapping[str, Any]], float]:
    return lambda r: _suite_value(r, checkpoint, category, key)


def standard_scores() -> list[Score]:
    """The scores at the runs' own budgets: held-out and suite, final and best."""
    out = []
    for cp in CHECKPOINTS:
        out += [Score("held-out", cp, k, lbl, up, _held_out(cp, k)) for k, lbl, up in METRICS]
        out += [
            Score("suite", cp, f"suite_{cat}_{k}", lbl, up, _suite(cp, cat, k))
            for cat, k, lbl, up in SUITE_METRICS
        ]
    return out


#: the axis of a learning curve for each equal budget: (record key, section, checkpoint)
_AXES = {
    "steps": ("env_steps", "equal env-steps", "at_steps"),
    "minutes": ("wall_time", "equal wall-clock", "at_minutes"),
}


def _run_end(result: Mapping[str, Any], axis: str) -> float:
    """Where a run ended on ``axis`` (its ``env_steps`` or training ``wall_time``; else its
    curve's last evaluation's)."""
    v = result.get(axis)
    if v is None:
        curve = result.get("curve") or []
        v = curve[-1].get(axis) if curve else None
    return math.nan if v is None else float(v)


def curve_at(result: Mapping[str, Any], axis: str, limit: float) -> dict[str, Any] | None:
    """The held-out evaluation of ``result``'s learning curve at ``limit`` on ``axis``
    (``env_steps``, or ``wall_time`` in seconds): the last one at or before it. None if the
    run ended before ``limit`` (it did not get that budget) or has no evaluation by then."""
    curve = result.get("curve") or []
    if not curve or not _run_end(result, axis) >= limit:
        return None
    before = [rec for rec in curve if rec.get(axis) is not None and float(rec[axis]) <= limit]
    return dict(before[-1]) if before else None


def _at(axis: str, limit: float, key: str) -> Callable[[Mapping[str, Any]], float]:
    def get(r: Mapping[str, Any]) -> float:
        rec = curve_at(r, axis, limit)
        return math.nan if rec is None else _value(rec, key)

    return get


def budget_scores(kind: str, limit: float) -> list[Score]:
    """The held-out scores at an equal budget: ``kind`` ``steps`` (``limit`` env-steps) or
    ``minutes`` (``limit`` seconds of training wall time)."""
    axis, section, checkpoint = _AXES[kind]
    at = limit if kind == "steps" else limit / 60.0  # shown in minutes
    return [
        Score(section, checkpoint, k, lbl, up, _at(axis, limit, k), at=at) for k, lbl, up in METRICS
    ]


def _positive(value: Any, option: str, kind: type) -> float | None:
    """``value`` of ``option`` as a positive ``kind`` (None stays None)."""
    if value is None:
        return None
    try:
        v = kind(value)
    except (TypeError, ValueError):
        raise UsageError(f"{option} must be a positive number, got {value!r}") from None
    if isinstance(value, bool) or not (math.isfinite(v) and v > 0) or v != float(value):
        raise UsageError(f"{option} must be a positive {kind.__name__}, got {value!r}")
    return float(v)


def equal_points(
    arms: Sequence[Arm], at_steps: Any = None, at_minutes: Any = None
) -> tuple[float | None, float | None]:
    """``(env-steps, wall seconds)`` of the equal budgets: the given ones (``at_minutes`` in
    minutes), by default the smallest final env-steps and the smallest training wall time
    of any run with a learning curve (None: no run has one). A point that no run reaches is
    a :class:`~agents.outputs.UsageError`."""
    steps = _positive(at_steps, "--at-steps", int)
    minutes = _positive(at_minutes, "--at-minutes", float)
    runs = [r for arm in arms for r in arm.results if r.get("curve")]
    out: list[float | None] = []
    for axis, given, option, scale in (
        ("env_steps", steps, "--at-steps", 1.0),
        ("wall_time", minutes, "--at-minutes", 60.0),
    ):
        ends = [e for e in (_run_end(r, axis) for r in runs) if math.isfinite(e)]
        if not ends:
            out.append(None)
            continue
        if given is None:
            out.append(min(ends))
            continue
        if given * scale > max(ends):
            raise UsageError(
                f"{option} {given:g} is beyond every run's end (the longest ends at "
                f"{max(ends) / scale:g})"
            )
        out.append(given * scale)
    return out[0], out[1]


def _estimate(results: Sequence[Mapping[str, Any]], score: Score, reps: int) -> dict[str, Any]:
    """Runs, IQM and CI of ``score`` over ``results`` (lower-is-better metrics are
    bootstrapped sign-flipped, then turned back, the interval round with them)."""
    v = np.array([score.get(r) for r in results], float)
    v = v[~np.isnan(v)]
    point, lo, hi = interval_estimate((v if score.up else -v)[:, None], reps=reps)
    if not score.up:
        point, lo, hi = -point, -hi, -lo
    return {"runs": len(v), "iqm": point, "ci_low": lo, "ci_high": hi}


def _groups(groups: Mapping[str, Sequence[Mapping[str, Any]]] | Sequence[Arm]) -> dict[str, Any]:
    if isinstance(groups, Mapping):
        return {str(k): list(v) for k, v in groups.items()}
    return {a.label: a.results for a in groups}


def score_table(
    groups: Mapping[str, Sequence[Mapping[str, Any]]] | Sequence[Arm],
    *,
    scores: Sequence[Score] | None = None,
    reps: int = 50_000,
) -> list[dict[str, Any]]:
    """One row per (arm, score): runs with a value, runs in all, IQM and its 95 % CI.
    ``groups``: label -> results, or :class:`Arm` s; ``scores``: default
    :func:`standard_scores`."""
    rows = []
    for label, results in _groups(groups).items():
        for s in standard_scores() if scores is None else scores:
            rows.append(
                {
                    "algo": label,
                    "section": s.section,
                    "checkpoint": s.checkpoint,
                    "at": s.at,
                    "metric": s.metric,
                    "label": s.label,
                    "of": len(results),
                    **_estimate(results, s, reps),
                }
            )
    return rows


def _finite(values: np.ndarray, up: bool) -> np.ndarray:
    v = values[~np.isnan(values)]
    return (v if up else -v)[:, None]


def improvement_table(
    groups: Mapping[str, Sequence[Mapping[str, Any]]] | Sequence[Arm],
    *,
    reference: str = REFERENCE,
    scores: Sequence[Score] | None = None,
    reps: int = 50_000,
) -> list[dict[str, Any]]:
    """P(arm > ``reference``) per (arm, score), with its 95 % CI (none without the
    reference arm; NaN where either side has no value)."""
    by = _groups(groups)
    if reference not in by:
        return []
    rows = []
    for label, results in by.items():
        if label == reference:
            continue
        for s in standard_scores() if scores is None else scores:
            x = _finite(np.array([s.get(r) for r in results], float), s.up)
            y = _finite(np.array([s.get(r) for r in by[reference]], float), s.up)
            p, lo, hi = probability_of_improvement(x, y, reps=reps)
            rows.append(
                {
                    "algo": label,
                    "reference": reference,
                    "section": s.section,
                    "checkpoint": s.checkpoint,
                    "at": s.at,
                    "metric": s.metric,
                    "label": s.label,
                    "poi": p,
                    "ci_low": lo,
                    "ci_high": hi,
                }
            )
    return rows


# ------------------------------------------------------------------------------ the curves
def curve_bands(
    results: Sequence[Mapping[str, Any]],
    key: str,
    *,
    axis: str = "env_steps",
    reps: int = CURVE_REPS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(x, IQM, CI low, CI high)`` of ``key`` over the runs' learning curves against
    ``axis`` (``env_steps`` or ``wall_time``), each run interpolated at the evaluations of
    the first run up to the shortest run."""
    curves = [
        r["curve"] for r in results if r.get("curve") and all(axis in rec for rec in r["curve"])
    ]
    if not curves:
        empty = np.zeros(0)
        return empty, empty, empty, empty
    end = min(float(c[-1][axis]) for c in curves)
    grid = np.array(sorted({float(rec[axis]) for rec in curves[0]} | {end}))
    grid = grid[grid <= end]
    runs = np.stack(
        [np.interp(grid, [float(r[axis]) for r in c], [_value(r, key) for r in c]) for c in curves]
    )
    est = np.array([interval_estimate(runs[:, i], reps=reps) for i in range(len(grid))])
    return grid, est[:, 0], est[:, 1], est[:, 2]


#: Colours before a line style repeats (matplotlib's default cycle), and the line styles.
_COLOURS = 10
_STYLES = ("-", "--", "-.", ":")
#: Columns of the legend below the panels.
_LEGEND_COLUMNS = 3


def plot_curves(arms: Sequence[Arm], steps: float | None, seconds: float | None) -> Any:
    """Success rate and return against env-steps (top) and wall-clock minutes (bottom),
    the equal budgets dotted.

    One legend below the panels, in :data:`_LEGEND_COLUMNS` columns, and the figure grows with
    its rows, so that the panels keep their size however many arms the report holds; arms
    after the first ten change line style, so that no two share colour and style."""
    from matplotlib.figure import Figure

    rows = -(-len(arms) // _LEGEND_COLUMNS)
    fig = Figure(figsize=(10, 6.5 + 0.2 * rows), layout="constrained")
    axes = fig.subplots(2, 2)
    panels = [("success_rate", "success rate"), ("mean_return", "mean return")]
    handles: dict[str, Any] = {}
    for row, (axis, xlabel, scale, point) in enumerate(
        [("env_steps", "env-steps", 1.0, steps), ("wall_time", "wall-clock minutes", 60.0, seconds)]
    ):
        for ax, (key, label) in zip(axes[row], panels, strict=True):
            for i, arm in enumerate(arms):
                x, mid, lo, hi = curve_bands(arm.results, key, axis=axis)
                if len(x) == 0:
                    continue
                name = f"{arm.label} (n={len(arm.results)})"
                colour, style = f"C{i % _COLOURS}", _STYLES[(i // _COLOURS) % len(_STYLES)]
                (line,) = ax.plot(x / scale, mid, color=colour, ls=style, label=name)
                ax.fill_between(x / scale, lo, hi, color=colour, alpha=0.15, lw=0)
                handles.setdefault(name, line)
            if point is not None:
                ax.axvline(point / scale, color="0.4", ls=":", lw=1)
            ends = [_run_end(r, axis) for a in arms for r in a.results if r.get("curve")]
            ends = [e for e in ends if e > 0]
            if ends and max(ends) > 20 * min(ends):  # budgets far apart: each one visible
                ax.set_xscale("symlog", linthresh=min(ends) / scale / 10)
            ax.set_xlim(left=0.0)  # env-steps and minutes start at 0 (symlog would go below)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(f"{label} (IQM, 95 % CI)")
            ax.grid(alpha=0.3)
    if handles:
        fig.legend(
            list(handles.values()),
            list(handles),
            loc="outside lower center",
            ncols=_LEGEND_COLUMNS,
            fontsize="small",
        )
    fig.suptitle(
        "Held-out evaluations over training: IQM over seeds, stratified bootstrap CI "
        "(dotted: the equal budgets)"
    )
    return fig


# ------------------------------------------------------------------------------ the expert
def _suite_of(version: str) -> Any:
    """The benchmark suite of ``version`` (the default one or its quick subset), or None."""
    from agents.evaluation import suite as suites

    for s in (suites.default_suite(), suites.quick_suite()):
        if s.version == version:
            return s
    return None


def expert_scores(
    version: str, cache: Path | None = None, log: Callable[[str], None] | None = None
) -> dict[str, Any] | None:
    """The expert's scores on the benchmark suite ``version`` (``run_suite("expert",
    ...)``; the default suite or its quick subset, else None): ``{"suite", "pendubot",
    "scores": {category: metrics}, "wall_time"}``.

    Read from ``cache`` (a previous ``expert.json``) if it holds the same suite and pendubot
    version; else computed: the default suite takes about 7 s in a process that has not run
    it before (one loaded core; the first run after an install also compiles the kernels,
    about 45 s)."""
    conditions = _suite_of(version)
    if conditions is None:
        return None
    if cache is not None:
        try:
            data = json.loads(Path(cache).read_text())
        except (OSError, ValueError):
            data = None
        if (
            isinstance(data, dict)
            and data.get("suite") == version
            and data.get("pendubot") == pendubot_env.__version__
            and isinstance(data.get("scores"), dict)
        ):
            return data
    from agents.evaluation.evaluate import run_suite, summarize_results

    if log is not None:
        log(f"the expert on suite {version} (cached in {EXPERT_FILE}) ...")
    t0 = time.perf_counter()
    scores = summarize_results(run_suite("expert", conditions))
    return json.loads(
        dumps_json(
            {
                "suite": version,
                "pendubot": pendubot_env.__version__,
                "policy": "expert",
                "scores": scores,
                "wall_time": time.perf_counter() - t0,
            }
        )
    )


# ------------------------------------------------------------------------------ the report
def _result_files(d: Path) -> list[Path]:
    jobs = grid_jobs(read_grid(d))
    return [Path(a) / f"s{s}" / RESULT_FILE for a, seeds in jobs.items() for s in seeds]


def inputs_digest(dirs: Sequence[Path], settings: Mapping[str, Any] | None = None) -> str:
    """SHA-256 of what a report is made of: each directory's name, ``sweep.json`` and the
    ``result.json`` of each of its jobs (absent ones count as absent), the settings and this
    module's code. A committed report whose digest differs from its results' is stale."""
    h = hashlib.sha256()
    for d in map(Path, dirs):
        name = d.resolve().name
        for rel in [Path(GRID_FILE), *_result_files(d)]:
            path = d / rel
            data = path.read_bytes() if path.is_file() else b"absent"
            h.update(f"{name}/{rel.as_posix()}\0".encode())
            h.update(hashlib.sha256(data).digest())
    h.update(dumps_json(dict(settings or {}), indent=None).encode())
    h.update(hashlib.sha256(Path(__file__).read_bytes()).digest())
    return h.hexdigest()


def _enc(v: Any) -> Any:
    """A number for ``report.json``: infinities as ``"inf"``/``"-inf"``, NaN as None."""
    if v is None or isinstance(v, str):
        return v
    v = float(v)
    if math.isnan(v):
        return None
    return ("inf" if v > 0 else "-inf") if math.isinf(v) else v


def _dec(v: Any) -> float:
    return math.nan if v is None else float(v)


def _encoded(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    keys = ("iqm", "poi", "ci_low", "ci_high", "at")
    return [{k: _enc(v) if k in keys else v for k, v in r.items()} for r in rows]


def _sig(v: float, n: int) -> str:
    if v == 0:
        return "0"
    if abs(v) < 1e-2:
        mant, exp = f"{v:.{n - 1}e}".split("e")
        return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"
    return f"{v:,.0f}" if abs(v) >= 10**n else f"{v:.{n}g}"


def _num(v: Any, metric: str) -> str:
    """A number of the report: success rates to 2 decimals, RMS to 3 significant digits,
    returns to 4; ``n/a`` for no value, ``inf`` for no steady state."""
    v = _dec(v)
    if math.isnan(v):
        return "n/a"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if "success" in metric:
        return f"{v:.2f}"
    return _sig(v, 3 if "rms" in metric else 4)


def ci_cell(row: Mapping[str, Any] | None, key: str = "iqm") -> str:
    """``IQM [low, high]``, with the runs it is of when some runs have no value."""
    if row is None or (key == "iqm" and not row["runs"]):
        return "missing"
    m = row["metric"]
    cell = f"{_num(row[key], m)} [{_num(row['ci_low'], m)}, {_num(row['ci_high'], m)}]"
    if key == "iqm" and row["runs"] < row["of"]:
        cell += f" ({row['runs']} of {row['of']} runs)"
    return cell


#: the main table's columns: (section, suite category or None, metric key, header)
MAIN_COLUMNS = (
    ("suite", "nominal", "success_rate", "nominal success"),
    ("suite", "reference", "success_rate", "reference success"),
    ("suite", "plant", "success_rate", "plant success"),
    ("suite", "nominal", "rms_error_median", "nominal RMS e (rad)"),
    ("held-out", None, "mean_return", "held-out return"),
)


def _metric(category: str | None, key: str) -> str:
    return key if category is None else f"suite_{category}_{key}"


def main_table(report: Mapping[str, Any]) -> str:
    """The report's main table (of :data:`REPORT_FILE`'s data): per arm and model, the
    runs and IQM [95 % CI] of the suite's success per category, its nominal median RMS and
    the held-out return; the expert's suite scores below (deterministic)."""
    idx = {(r["algo"], r["section"], r["checkpoint"], r["metric"]): r for r in report["scores"]}
    lines = [
        "| algorithm | model | runs | " + " | ".join(c[3] for c in MAIN_COLUMNS) + " |",
        "|---|---|---|" + "---|" * len(MAIN_COLUMNS),
    ]
    for arm in report["arms"]:
        for cp in CHECKPOINTS:
            cells = [
                ci_cell(idx.get((arm["label"], s, cp, _metric(cat, k))))
                for s, cat, k, _ in MAIN_COLUMNS
            ]
            lines.append(
                f"| {arm['label']} | {cp} | {arm['runs']} of {arm['jobs']} | "
                + " | ".join(cells)
                + " |"
            )
    expert = report.get("expert")
    if expert:
        sc = expert["scores"]
        cells = [
            "-" if cat is None else _num(_value(sc.get(cat), k), _metric(cat, k))
            for _, cat, k, _ in MAIN_COLUMNS
        ]
        lines.append("| expert | - | deterministic | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _model(row: Mapping[str, Any]) -> str:
    if row["checkpoint"] == "at_steps":
        return f"at {_dec(row['at']):,.0f} env-steps"
    if row["checkpoint"] == "at_minutes":
        return f"at {_dec(row['at']):.3g} min"
    return str(row["checkpoint"])


def budget_table(report: Mapping[str, Any], checkpoint: str) -> str:
    """The held-out scores at an equal budget (``at_steps`` or ``at_minutes``), per arm."""
    rows = [r for r in report["scores"] if r["checkpoint"] == checkpoint]
    span = report["points"][checkpoint]["read"]
    unit = "env-steps" if checkpoint == "at_steps" else "min"
    lines = [
        "| algorithm | runs at the point | held-out success | held-out return | held-out "
        f"median RMS (rad) | evaluations read, {unit} |",
        "|---|---|---|---|---|---|",
    ]
    for arm in report["arms"]:
        by = {r["metric"]: r for r in rows if r["algo"] == arm["label"]}
        runs = by["success_rate"]["runs"] if by else 0
        read = span.get(arm["label"])
        where = "-" if not read else " to ".join(dict.fromkeys(_sig(v, 4) for v in read))
        cells = [ci_cell(by.get(k)) for k in ("success_rate", "mean_return", "rms_error_median")]
        lines.append(
            f"| {arm['label']} | {runs} of {arm['runs']} | " + " | ".join(cells) + f" | {where} |"
        )
    return "\n".join(lines)


def missing_summary(report: Mapping[str, Any]) -> list[str]:
    """One line per arm and status of the jobs without a complete result: ``ppo: s2, s3 not
    run yet``, ``ppo: s4 (at 81,920 env-steps) interrupted`` (its checkpoint's); failed jobs
    with their errors."""
    groups: dict[tuple[str, str], list[str]] = {}
    for m in report["missing"]:
        text = f"s{m['seed']}"
        if m.get("checkpoint_steps") is not None:
            text += f" (at {int(m['checkpoint_steps']):,} env-steps)"
        if m.get("error"):
            text += f" ({m['error']})"
        groups.setdefault((m["label"], m["status"]), []).append(text)
    return [f"{label}: {', '.join(jobs)} {status}" for (label, status), jobs in groups.items()]


def _grid_line(g: Mapping[str, Any]) -> str:
    budget = g.get("budget") or {}
    value = budget.get("value")
    return (
        f"- `{g['name']}`: algorithms {', '.join(g['algos'])}; seeds {g['seeds']}; env "
        f"{g.get('env_id')}; budget {budget.get('kind')}{'' if value is None else f' {value}'}"
        f"; {g['complete']} of {g['jobs']} jobs complete."
    )


def _poi_cells(r: Mapping[str, Any]) -> str:
    if r["poi"] is None:
        return "missing | -"
    return f"{_num(r['poi'], 'p')} | [{_num(r['ci_low'], 'p')}, {_num(r['ci_high'], 'p')}]"


def is_current(report: Mapping[str, Any], dirs: Sequence[Path]) -> bool:
    """Whether ``report`` (a :data:`REPORT_FILE`'s data) is of the results now in ``dirs``
    (its :func:`inputs_digest` with its own settings), with the default settings."""
    settings = {k: report.get("settings", {}).get(k) for k in DEFAULT_SETTINGS}
    return settings == DEFAULT_SETTINGS and report.get("digest") == inputs_digest(dirs, settings)


def _long_tables(report: Mapping[str, Any]) -> list[str]:
    """The probability of improvement and every score, one row each."""
    lines = []
    if report["settings"]["reference"] is None:
        lines += [f"No `{REFERENCE}` in the first directory: no probability of improvement.", ""]
    if report["improvement"]:
        ref = report["settings"]["reference"]
        lines += [
            f"## Probability of improvement over {ref}",
            "",
            f"P(a run of the algorithm scores better than a run of {ref}), ties a half, "
            "with a 95 % CI from resampling both independently.",
            "",
            "| algorithm | section | model | metric | P(better) | 95 % CI |",
            "|---|---|---|---|---:|---|",
        ]
        lines += [
            f"| {r['algo']} | {r['section']} | {_model(r)} | {r['label']} | {_poi_cells(r)} |"
            for r in report["improvement"]
        ]
        lines.append("")
    lines += [
        "## Every score",
        "",
        "| algorithm | section | model | metric | runs | IQM [95 % CI] |",
        "|---|---|---|---|---:|---|",
    ]
    lines += [
        f"| {r['algo']} | {r['section']} | {_model(r)} | {r['label']} | {r['runs']} | "
        f"{ci_cell(r)} |"
        for r in report["scores"]
    ]
    return lines


def _budget_section(report: Mapping[str, Any]) -> list[str]:
    pts = report["points"]
    if not pts:
        return []
    lines = [
        "## At equal budgets",
        "",
        "Read from each run's learning curve: the last held-out evaluation at or before the "
        "point (the curve's evaluations use the held-out starts of `pendubot train`, not the "
        "benchmark suite). A run that ended before the point did not get that budget and is "
        "left out. Defaults: the smallest final env-steps of any run and the smallest "
        "training wall time of any run (`--at-steps N`, `--at-minutes M` choose others).",
        "",
    ]
    for cp, what in (("at_steps", "env-steps"), ("at_minutes", "minutes of training wall time")):
        if cp in pts:
            at = _dec(pts[cp]["at"])
            shown = f"{at:,.0f}" if cp == "at_steps" else f"{at:.4g}"
            lines += [f"At {shown} {what}:", "", budget_table(report, cp), ""]
    return lines


def render_markdown(report: Mapping[str, Any]) -> str:
    """``report.md`` from :data:`REPORT_FILE`'s data."""
    s = report["settings"]
    lines = ["# Sweep report", "", *[_grid_line(g) for g in report["grids"]], ""]
    lines += [
        "## At each run's own budget",
        "",
        "Interquartile mean (IQM) over runs with a 95 % stratified-bootstrap confidence "
        f"interval ({s['reps']:,} resamples), of the final model and the best checkpoint: "
        f"on the benchmark suite ({report['suite_note']}; the nominal RMS is the median over "
        "the nominal episodes) and, for the return, on the held-out starts. 'missing': no "
        "run has the score (a result written before the suite was scored).",
        "",
        main_table(report),
        "",
        *_budget_section(report),
        *_long_tables(report),
    ]
    gone = missing_summary(report)
    if gone:
        lines += ["", "## Jobs without a complete result (not in the statistics)", ""]
        lines += [f"- {g}" for g in gone]
    lines += [
        "",
        f"Learning curves: `curves.png`; the numbers: `scores.csv`, `improvement.csv`, "
        f"`{REPORT_FILE}`.",
    ]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ writing it
def _suite_versions(arms: Sequence[Arm]) -> list[str]:
    return sorted(
        {
            str(r["suite"]["suite"])
            for a in arms
            for r in a.results
            if isinstance(r.get("suite"), Mapping) and r["suite"].get("suite")
        }
    )


def _expert_part(
    arms: Sequence[Arm], cache: Path | None, use: bool, log: Callable[[str], None] | None
) -> tuple[dict[str, Any] | None, str]:
    """The expert's scores on the results' suite (None if there is not exactly one, or it
    is not the default suite or its subset) and what the report says of the suite."""
    versions = _suite_versions(arms)
    if not versions:
        return None, "no result has suite scores"
    if len(versions) > 1:
        return None, f"the results mix suites {', '.join(versions)}: no expert row"
    note = f"suite {versions[0]}"
    found = expert_scores(versions[0], cache, log) if use else None
    if found is None:
        return None, note + (", no expert row" if use else "")
    return found, note + "; the expert is a reference row, deterministic, not bootstrapped"


def _read_span(arm: Arm, axis: str, limit: float, scale: float) -> list[float] | None:
    """The first and last position of the evaluations read at ``limit`` over the runs."""
    recs = [curve_at(r, axis, limit) for r in arm.results]
    xs = [float(rec[axis]) / scale for rec in recs if rec is not None]
    return [min(xs), max(xs)] if xs else None


def _points(arms: Sequence[Arm], steps: float | None, seconds: float | None) -> Any:
    """The equal budgets' scores and, per arm, where the evaluations read lie."""
    scores: list[Score] = []
    points: dict[str, Any] = {}
    for kind, limit in (("steps", steps), ("minutes", seconds)):
        if limit is None:
            continue
        axis, _, checkpoint = _AXES[kind]
        scale = 1.0 if kind == "steps" else 60.0
        scores += budget_scores(kind, limit)
        points[checkpoint] = {
            "at": limit / scale,
            "read": {a.label: _read_span(a, axis, limit, scale) for a in arms},
        }
    return scores, points


def build_report(
    dirs: Sequence[Path],
    *,
    at_steps: Any = None,
    at_minutes: Any = None,
    reps: int = 50_000,
    expert: bool = True,
    expert_cache: Path | None = None,
    log: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], list[Arm]]:
    """The report's data (:data:`REPORT_FILE`, JSON-ready: infinities as ``"inf"``) and its
    arms; see the module docstring. :class:`~agents.outputs.UsageError` for bad values, a
    directory that is not a sweep, or no complete result at all."""
    steps_opt = _positive(at_steps, "--at-steps", int)
    minutes_opt = _positive(at_minutes, "--at-minutes", float)
    paths = _check_dirs(dirs)
    arms, missing, grids = collect_arms(paths)
    if not any(a.results for a in arms):
        names = ", ".join(str(p) for p in paths)
        raise UsageError(f"--report {names}: no job has a complete {RESULT_FILE} yet")
    steps, seconds = equal_points(arms, steps_opt, minutes_opt)
    extra, points = _points(arms, steps, seconds)
    scores = [*standard_scores(), *extra]
    ref = next((a.label for a in arms if a.algo == REFERENCE and a.source == paths[0]), None)
    rows = score_table(arms, scores=scores, reps=reps)
    poi = [] if ref is None else improvement_table(arms, reference=ref, scores=scores, reps=reps)
    found, note = _expert_part(arms, expert_cache, expert, log)
    settings = {"reps": reps, "at_steps": steps_opt, "at_minutes": minutes_opt, "expert": expert}
    report = {
        "digest": inputs_digest(paths, settings),
        "settings": {**settings, "reference": ref},
        "grids": grids,
        "arms": [
            {
                "label": a.label,
                "algo": a.algo,
                "source": a.source.resolve().name,
                "runs": len(a.results),
                "jobs": a.jobs,
            }
            for a in arms
        ],
        "points": points,
        "scores": _encoded(rows),
        "improvement": _encoded(poi),
        "suite_note": note,
        "expert": found,
        "missing": missing,
        "pendubot": pendubot_env.__version__,
    }
    return json.loads(dumps_json(report)), arms


def report_dir(dirs: Sequence[Path], out: Path | None = None) -> Path:
    """Where the report of ``dirs`` goes: ``out``; else ``DIR/report`` for one directory and
    ``PARENT/report`` for several in one parent directory (others need ``out``)."""
    if out is not None:
        return Path(out)
    paths = [Path(d) for d in dirs]
    if len(paths) == 1:
        return paths[0] / "report"
    parents = {p.resolve().parent for p in paths}
    if len(parents) > 1:
        raise UsageError("--out REPORT_DIR is needed: the directories have no common parent")
    return parents.pop() / "report"


def write_report(
    dirs: Path | str | Sequence[Path | str],
    *,
    out: Path | None = None,
    at_steps: Any = None,
    at_minutes: Any = None,
    reps: int = 50_000,
    expert: bool = True,
    log: Callable[[str], None] | None = None,
) -> Path:
    """Write the report of the sweep directories ``dirs`` (one, or several compared in one
    table) to :func:`report_dir` (see the module docstring); return its path.

    ``at_steps``, ``at_minutes``: the equal budgets (default: the smallest final env-steps
    and training wall time of any run); ``expert``: the expert's reference row (cached in
    the report directory's :data:`EXPERT_FILE`). Everything is checked, and the results read,
    before anything is written; a problem is a :class:`~agents.outputs.UsageError`."""
    paths = [Path(dirs)] if isinstance(dirs, str | Path) else [Path(d) for d in dirs]
    paths = _check_dirs(paths)
    target = report_dir(paths, out)
    outdir = OutputDir(target, command="sweep --report", overwrite=True)
    report, arms = build_report(
        paths,
        at_steps=at_steps,
        at_minutes=at_minutes,
        reps=reps,
        expert=expert,
        expert_cache=target / EXPERT_FILE,
        log=log,
    )
    text = render_markdown(report)
    pts = report["points"]
    fig = plot_curves(
        arms,
        pts["at_steps"]["at"] if "at_steps" in pts else None,
        60.0 * pts["at_minutes"]["at"] if "at_minutes" in pts else None,
    )
    with outdir:
        outdir.write_text("report.md", text)
        outdir.write_csv("scores.csv", report["scores"], SCORE_COLUMNS)
        outdir.write_csv("improvement.csv", report["improvement"], IMPROVEMENT_COLUMNS)
        outdir.write_json(REPORT_FILE, report, indent=1)
        if report["expert"]:
            outdir.write_json(EXPERT_FILE, report["expert"], indent=1)
        outdir.savefig("curves.png", fig, dpi=80)
    if log is not None:
        log(text)
    return outdir.path


SCORE_COLUMNS = ("algo", "section", "checkpoint", "at", "metric", "runs", "of", "iqm",
                 "ci_low", "ci_high")  # fmt: skip
IMPROVEMENT_COLUMNS = ("algo", "reference", "section", "checkpoint", "at", "metric", "poi",
                       "ci_low", "ci_high")  # fmt: skip
