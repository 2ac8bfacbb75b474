"""``pendubot compare``: every policy on the versioned benchmark suite, side by side.

For each policy (the controllers of :data:`agents.policies.registry.POLICY_NAMES` and the shipped RL
agents, or those given with ``--policy``) the suite of
:func:`agents.evaluation.suite.default_suite` is run (every policy in one closed loop,
:func:`agents.evaluation.evaluate.run_policies`, each result that of the policy's own run) and
scored by :mod:`agents.evaluation.metrics`; then the
region-of-attraction maps of :mod:`agents.evaluation.roa` are drawn. Written to ``--out``:

==================  ===========================================================================
file                content
==================  ===========================================================================
summary.md, .csv    one row per policy: success rate per category, steady-state error, effort,
                    chattering, region-of-attraction share, run time (``seconds``: its own
                    ``predict`` calls and scoring plus an equal share of the shared simulation)
results.csv         one row per (policy, condition) with every metric
suite.json          the suite's definition and version, the metrics' thresholds, the packages
tracking.png        tracking error and torque over time in the paper's case, every policy
metrics.png         bar charts of the summary
roa_*.png, .npz     region-of-attraction maps (one per policy and ``roa_all.png``)
run_manifest.json   the files of this run and its status (:class:`agents.outputs.OutputDir`)
==================  ===========================================================================

``--out`` must be empty, or hold a previous run and ``--overwrite`` be given: the previous
run's files are then removed first, so that the directory never mixes two runs.
"""

from __future__ import annotations

import contextlib
import math
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.evaluate import (
    EpisodeResult,
    format_table,
    run_policies,
    summarize_results,
)
from agents.evaluation.metrics import METRIC_NAMES, MetricsConfig, config_dict
from agents.evaluation.suite import Suite
from agents.outputs import OutputDir, atomic_path
from agents.policies.registry import (
    check_distinct,
    describe_policy,
    policy_label,
    policy_labels,
)

__all__ = ["SUMMARY_COLUMNS", "compare", "plot_bars", "summary_row"]

#: Columns of summary.md / summary.csv.
SUMMARY_COLUMNS = (
    "policy",
    "success_nominal",
    "success_reference",
    "success_plant",
    "rms_error",
    "max_error",
    "convergence_time",
    "control_effort",
    "peak_torque",
    "saturation_fraction",
    "torque_tv_per_s",
    "hf_power_share",
    "roa_fraction",
    "seconds",
)


def summary_row(
    policy: str, results: Sequence[EpisodeResult], seconds: float, label: str | None = None
) -> dict[str, Any]:
    """One summary row: success rate per category; medians (means for the effort and the
    saturation share) of the other metrics over the *nominal* category's finite values.

    ``label`` is the row's ``policy`` column (default
    :func:`agents.policies.registry.policy_label`).
    """
    s = summarize_results(results)
    nom = s.get("nominal", s["all"])
    row: dict[str, Any] = {"policy": policy_label(policy) if label is None else label}
    for cat in ("nominal", "reference", "plant"):
        row[f"success_{cat}"] = s[cat]["success_rate"] if cat in s else math.nan
    for key in (
        "rms_error",
        "max_error",
        "convergence_time",
        "peak_torque",
        "torque_tv_per_s",
        "hf_power_share",
    ):
        row[key] = nom[f"{key}_median"]
    row["control_effort"] = nom["control_effort_mean"]
    row["saturation_fraction"] = nom["saturation_fraction_mean"]
    row["seconds"] = seconds
    return row


def _plot_tracking(trajs: dict[str, Any], labels: dict[str, str], path: Path) -> None:
    # the object-oriented API draws off-screen without switching the process's backend,
    # so notebooks keep plotting inline
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    _fixed_layout(fig, left=0.8, right=0.15, bottom=0.5, top=0.35, wgap=0.0, hgap=0.12)
    for name, tr in trajs.items():
        if tr is None:
            continue
        e = tr.tracking_error
        ax1.semilogy(tr.time, np.maximum(np.abs(e), 1e-7), lw=0.9, label=labels[name])
        # a chattering torque (first-order sliding mode) is drawn faint, behind the others
        chatter = tr.torque.size > 1 and np.mean(np.abs(np.diff(tr.torque))) / tr.dt > 10.0
        ax2.plot(
            tr.time[:-1],
            tr.torque,
            lw=0.5 if chatter else 0.9,
            alpha=0.3 if chatter else 1.0,
            zorder=1 if chatter else 2,
            label=labels[name],
        )
    ax1.set_ylabel("|q2 - r| (rad)")
    ax1.set_title("The paper's case: x0 = (1.3, 0.2, 0, 0), w0 = (0, 1)")
    ax1.legend(fontsize=7, ncol=2)
    ax2.set_ylabel("torque (N m)")
    ax2.set_xlabel("time (s)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)


def plot_bars(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """``metrics.png``: bar charts of summary rows (:func:`summary_row`; ``policy`` labels the
    bars), one panel per headline column, ``n/a`` where a value is not finite; written
    atomically."""
    # the object-oriented API draws off-screen without switching the process's backend,
    # so notebooks keep plotting inline
    from matplotlib.figure import Figure

    panels = [
        ("success_nominal", "success rate, nominal", False),
        ("success_plant", "success rate, perturbed plants", False),
        ("rms_error", "steady-state RMS error (rad)", True),
        ("control_effort", "effort, integral tau^2 (N^2 m^2 s)", False),
        ("torque_tv_per_s", "torque TV per second (N m/s)", True),
        ("roa_fraction", "region of attraction (share of grid)", False),
    ]
    labels = [r["policy"] for r in rows]
    # the rotated tick labels hang below each panel and, the first, left of it
    hang = _ROTATED_INCH_PER_CHAR * max(map(len, labels), default=0) + 0.25  # and the tick
    first = _ROTATED_INCH_PER_CHAR * len(labels[0]) if labels else 0.0
    fig = Figure(figsize=(13, 6.5 + 2 * max(0.0, hang - 0.8)))
    axes = fig.subplots(2, 3)
    _fixed_layout(fig, left=max(0.65, first + 0.35), right=0.15, bottom=hang, top=0.3,
                  wgap=0.75, hgap=hang + 0.3)  # fmt: skip
    for ax, (key, title, log) in zip(axes.ravel(), panels, strict=True):
        vals = np.array([float(r.get(key, math.nan)) for r in rows])
        shown = np.where(np.isfinite(vals), vals, 0.0)
        ax.bar(range(len(rows)), shown, color="C0")
        for i, v in enumerate(vals):
            if not np.isfinite(v):
                ax.text(
                    i,
                    0.02,
                    "n/a",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                    transform=ax.get_xaxis_transform(),
                )
        if log and np.any(shown > 0):
            ax.set_yscale("log")
        ax.set_title(title, fontsize=9)
        ax.set_xticks(range(len(rows)), labels, rotation=45, ha="right", fontsize=7)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)


#: How far a 7 pt tick label rotated by 45 degrees reaches per character, down or left, inch
#: (DejaVu Sans: up to about 0.7 em a character, for "+", "(", lower case and spaces).
_ROTATED_INCH_PER_CHAR = 7 / 72 * 0.7 * math.sqrt(0.5)


def _fixed_layout(
    fig: Any, *, left: float, right: float, bottom: float, top: float, wgap: float, hgap: float
) -> None:
    """Place ``fig``'s grid of panels with fixed margins and gaps in inches (no layout
    engine: the constrained layout cost about half of a figure's drawing)."""
    w, h = fig.get_figwidth(), fig.get_figheight()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    pw = (w - left - right - (cols - 1) * wgap) / cols
    ph = (h - bottom - top - (rows - 1) * hgap) / rows
    fig.subplots_adjust(left=left / w, right=1.0 - right / w, bottom=bottom / h,
                        top=1.0 - top / h, wspace=wgap / pw, hspace=hgap / ph)  # fmt: skip


def _versions() -> dict[str, str]:
    """Versions of the packages that shape the results (read without importing them)."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for dist in ("pendubot", "numpy", "scipy", "gymnasium", "numba", "stable-baselines3", "torch"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[dist] = metadata.version(dist)
    return out


def compare(
    policies: Sequence[str],
    *,
    suite: Suite,
    out: Path,
    grid: int = 41,
    progress: bool = True,
    overwrite: bool = False,
) -> list[dict[str, Any]]:
    """Run ``policies`` on ``suite``, write the files of the module docstring, return the
    summary rows.

    ``out`` and the policies are checked before anything is computed: ``out`` must be empty
    unless ``overwrite`` (:class:`agents.outputs.OutputDir`), the policies distinct
    (:func:`agents.policies.registry.check_distinct`); every file is written atomically.
    """
    from agents.evaluation.roa import check_grid, run_maps

    policies = check_distinct(policies)
    if grid:
        check_grid(grid)
    target = OutputDir(out, command="compare", overwrite=overwrite)
    labels = dict(zip(policies, policy_labels(policies), strict=True))
    all_rows, summary, paper_trajs = _run_suites(policies, suite, labels, progress)
    maps = []
    if grid:
        maps = run_maps(
            policies,
            grid=grid,
            out=None,
            duration=10.0,
            dt=suite.dt,
            w0=(0.0, 1.0),
            progress=progress,
            together=True,
        )
        for row, m in zip(summary, maps, strict=True):
            row["roa_fraction"] = m.fraction
    with target:
        _write_outputs(
            target,
            suite,
            policies,
            labels,
            all_rows=all_rows,
            summary=summary,
            paper_trajs=paper_trajs,
            maps=maps,
            grid=grid,
        )
    return summary


def _run_suites(
    policies: Sequence[str], suite: Suite, labels: Mapping[str, str], progress: bool
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[str, Any]]:
    """Every policy on the suite, all in one closed loop
    (:func:`agents.evaluation.evaluate.run_policies`): the rows of ``results.csv``, those of
    ``summary.csv`` and each policy's trajectory of the paper's case (``nominal/paper``; None
    if the suite has none)."""
    from tqdm import tqdm

    all_rows: list[dict[str, Any]] = []
    summary: list[dict[str, Any]] = []
    paper_trajs: dict[str, Any] = {}
    n = len(suite.conditions)
    with tqdm(
        total=n * len(policies), desc="benchmark suite", unit="episode", disable=not progress
    ) as bar:
        runs = run_policies(
            policies,
            suite.conditions,
            duration=suite.duration,
            dt=suite.dt,
            keep_trajectories=True,
            progress=bar,
        )
    for name, (res, seconds) in zip(policies, runs, strict=True):
        all_rows += [{**r.row(), "policy": labels[name]} for r in res]
        paper_trajs[name] = next(
            (r.trajectory for r in res if r.condition.name == "nominal/paper"), None
        )
        summary.append(summary_row(name, res, seconds, labels[name]))
    return all_rows, summary, paper_trajs


def _write_outputs(
    target: OutputDir,
    suite: Suite,
    policies: Sequence[str],
    labels: dict[str, str],
    *,
    all_rows: list[dict[str, Any]],
    summary: list[dict[str, Any]],
    paper_trajs: dict[str, Any],
    maps: Sequence[Any],
    grid: int,
) -> None:
    """The files of the module docstring, into ``target``."""
    from agents.evaluation.roa import write_maps

    n = len(suite.conditions)
    header = (
        f"Benchmark suite v{suite.version}: {n} episodes of {suite.duration:g} s at dt = "
        f"{suite.dt:g} s per policy. Success = not terminated and RMS error over "
        f"[{MetricsConfig().window_start:g}, {suite.duration:g}] s below "
        f"{MetricsConfig().success_rms:g} rad. Error, convergence, torque and chattering "
        "columns: medians over the nominal episodes (effort, saturation: means)."
    )
    target.write_csv(
        "results.csv",
        all_rows,
        ["policy", "condition", "category", "group", "alpha", "amplitude", *METRIC_NAMES],
    )
    target.write_csv("summary.csv", summary, SUMMARY_COLUMNS)
    target.write_text("summary.md", header + "\n\n" + format_table(summary, SUMMARY_COLUMNS) + "\n")
    target.write_json(
        "suite.json",
        {
            **suite.to_dict(),
            "policies": {p: describe_policy(p) for p in policies},
            "labels": labels,
            "metrics_config": config_dict(MetricsConfig()),
            "roa": {"grid": grid, "duration": 10.0, "w0": [0.0, 1.0]},
            "versions": _versions(),
        },
    )
    _plot_tracking(paper_trajs, labels, target.register("tracking.png"))
    plot_bars(summary, target.register("metrics.png"))
    if maps:
        write_maps(maps, target)
