"""The sweep's section of ``docs/rl.md``: the report of the committed sweep results
(``benchmarks/results/sweep/DIR/``: ``sweep.json`` and ``ALGO/sSEED/result.json``).

Unlike a slow table it needs no ``--slow``: the report is a few seconds of bootstrap over
committed files (the expert's scores are cached in the report directory). Every run of
``python -m benchmarks.regenerate_docs`` checks that the committed report,
``benchmarks/results/sweep/report/`` (``report.json``, ``report.md``, the CSVs and
``curves.png``, the figure of the docs), is the report of the committed results
(:func:`agents.rl.sweep_report.is_current`: a digest of every ``sweep.json`` and
``result.json`` and of the report's code), rewrites it if not (``--check``: exit 1 naming
it), and renders the block from its ``report.json``. Without any committed result the block
says so, and names the jobs not run yet.

The directories are ``standard`` (the grid at each algorithm's standard budget) first, then
the others in alphabetical order; the probability of improvement is over the first one's
``ppo``.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

from benchmarks.tables.common import REGENERATE, ResultsTable

#: the committed sweeps, relative to the repository
SWEEP_ROOT = "benchmarks/results/sweep"
#: the committed report of them (its figure is the docs')
REPORT_DIR = f"{SWEEP_ROOT}/report"
#: the directory that comes first (the reference's)
FIRST = "standard"
#: the docs page's way to the repository (the block stands in docs/rl.md)
UP = ".."


def sweep_dirs(root: Path) -> list[Path]:
    """The committed sweep directories (those with a ``sweep.json``): ``standard`` first."""
    base = root / SWEEP_ROOT
    if not base.is_dir():
        return []
    found = sorted(d for d in base.iterdir() if (d / "sweep.json").is_file())
    return sorted(found, key=lambda d: d.name != FIRST)


def report_command(dirs: list[Path]) -> str:
    """The ``pendubot sweep --report`` command line of the committed report."""
    names = " ".join(f"{SWEEP_ROOT}/{d.name}" for d in dirs)
    return f"pendubot sweep --report {names} --out {REPORT_DIR}"


def _collect(dirs: list[Path]) -> tuple[list[Any], list[dict[str, Any]], list[dict[str, Any]]]:
    from agents.rl.sweep_report import collect_arms

    return collect_arms(dirs)


def _report(root: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((root / REPORT_DIR / "report.json").read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def stale(root: Path) -> list[str]:
    """What makes the committed report stale (empty: it is the report of the committed
    results, or there is no complete result to report)."""
    from agents.rl.sweep_report import is_current

    dirs = sweep_dirs(root)
    if not dirs or not any(a.results for a in _collect(dirs)[0]):
        return []
    report = _report(root)
    if report is None:
        return [f"{REPORT_DIR}/report.json is missing"]
    if not is_current(report, dirs):
        return [f"{REPORT_DIR}/report.json is not the report of the results in {SWEEP_ROOT}/"]
    return []


def write(root: Path) -> None:
    """Rewrite the committed report (``pendubot sweep --report ... --out REPORT_DIR``)."""
    from agents.rl.sweep_report import write_report

    write_report(sweep_dirs(root), out=root / REPORT_DIR)


def _pending(dirs: list[Path]) -> str:
    """The block while no job has a complete result: the grids and their jobs."""
    if not dirs:
        return (
            f"*No sweep results are committed yet under `{SWEEP_ROOT}/`.* "
            f"`pendubot sweep --algos ppo --seeds 0,1,2,3,4 --out {SWEEP_ROOT}/{FIRST}` runs "
            f"the grid; `{REGENERATE}` then puts its report here."
        )
    _, missing, grids = _collect(dirs)
    lines = [
        f"*No sweep job has a complete result yet under `{SWEEP_ROOT}/`: no numbers.*",
        "",
        *[f"- `{g['name']}`: {g['complete']} of {g['jobs']} jobs complete." for g in grids],
    ]
    return "\n".join(lines + _missing_lines(missing))


def _missing_lines(missing: list[dict[str, Any]]) -> list[str]:
    from agents.rl.sweep_report import missing_summary

    gone = missing_summary({"missing": missing})
    if not gone:
        return ["", "Every job of the grids is complete."]
    return ["", "Jobs missing from the statistics (the grid spans several sessions):", ""] + [
        f"- {g}" for g in gone
    ]


def block(root: Path, up: str = UP) -> str:
    """The block of ``docs/rl.md`` (``up`` the way from the page to the repository, ``"."``
    for the README): the committed report's main table, the jobs missing, the figure (or,
    without complete results, what there is)."""
    from agents.rl.sweep_report import main_table

    dirs = sweep_dirs(root)
    if not dirs or not any(a.results for a in _collect(dirs)[0]):
        return _pending(dirs)
    report = _report(root)
    if report is None:
        return f"*The report of the committed sweep results is missing: `{REGENERATE}` writes it.*"
    grids = "; ".join(f"{g['name']}, {g['complete']} of {g['jobs']} jobs" for g in report["grids"])
    lines = [
        f"*The report of the committed results in `{SWEEP_ROOT}/` ({grids}): "
        f"`{report_command(dirs)}` (by `{REGENERATE}`), {report['suite_note']}; IQM over runs "
        f"[95 % stratified-bootstrap CI, {report['settings']['reps']:,} resamples].*",
        "",
        main_table(report),
        *_missing_lines(report["missing"]),
        "",
        f"At equal env-steps and equal wall-clock, and the probability of improvement over "
        f"PPO: [`{REPORT_DIR}/report.md`]({up}/{REPORT_DIR}/report.md).",
        "",
        f"![the sweep's learning curves]({up}/{REPORT_DIR}/curves.png)",
    ]
    return "\n".join(lines)


def readme_block(root: Path) -> str:
    """The same block in the README (its links from the repository's root)."""
    return block(root, up=".")


def _complete(run_dirs: list[Path]) -> list[dict[str, Any]]:
    """The ``result.json`` of the jobs in ``run_dirs`` that are complete."""
    from agents.rl.sweep import read_results

    results = (read_results(d) for d in run_dirs)
    return [r for r in results if r is not None and r.get("status") == "complete"]


def cost_rows(root: Path) -> list[dict[str, Any]]:
    """What the committed grids cost, from their complete jobs' ``result.json``: per grid and
    algorithm, the jobs complete of those of ``sweep.json``, the env-steps per job, the
    training wall time per job (``wall_time``: summed over a resumed job's sessions) and its
    sum in core-hours (each job trains on one core)."""
    from agents.rl.sweep import grid_jobs

    rows = []
    for d in sweep_dirs(root):
        for algo, seeds in grid_jobs(json.loads((d / "sweep.json").read_text())).items():
            done = _complete([d / algo / f"s{seed}" for seed in seeds])
            walls = sorted(float(r["wall_time"]) for r in done)
            steps = sorted({int(r["env_steps"]) for r in done})
            rows.append(
                {
                    "grid": d.name,
                    "algo": algo,
                    "jobs": len(seeds),
                    "complete": len(done),
                    "env_steps": steps,
                    "walls": walls,
                    "core_hours": sum(walls) / 3600.0,
                }
            )
    return rows


def _minutes(walls: list[float]) -> str:
    """``median (min-max)`` of the wall times ``walls`` (seconds), in minutes."""
    if not walls:
        return "-"
    mid = statistics.median(walls) / 60.0
    return f"{mid:.0f} ({min(walls) / 60.0:.0f}-{max(walls) / 60.0:.0f})"


def cost_block(root: Path) -> str:
    """The table of ``docs/sweep.md``'s cost section: :func:`cost_rows` with a total."""
    rows = cost_rows(root)
    if not rows:
        return f"*No sweep results are committed yet under `{SWEEP_ROOT}/`.*"
    lines = [
        f"*From the committed `result.json` files under `{SWEEP_ROOT}/` (by `{REGENERATE}`): "
        "each complete job's training wall time, on one core of the 2-core development "
        "machine, most of them while other work shared it.*",
        "",
        "| grid | algorithm | jobs complete | env-steps per job | wall per job, min: median "
        "(range) | core-hours |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        steps = ", ".join(f"{s:,}" for s in r["env_steps"]) or "-"
        lines.append(
            f"| {r['grid']} | {r['algo']} | {r['complete']} of {r['jobs']} | {steps} | "
            f"{_minutes(r['walls'])} | {r['core_hours']:.2f} |"
        )
    done = sum(r["complete"] for r in rows)
    jobs = sum(r["jobs"] for r in rows)
    total = sum(r["core_hours"] for r in rows)
    lines.append(f"| all | | {done} of {jobs} | | | {total:.1f} |")
    return "\n".join(lines)


#: the grid of the SB3 runs of the SB3-against-SBX measurement, and the point it compares at
SB3_VS_SBX = "sb3-vs-sbx"
SB3_VS_SBX_STEPS = 100_000


def sb3_vs_sbx_rows(root: Path, reps: int = 50_000) -> list[dict[str, Any]]:
    """Per SBX twin of an algorithm the SB3 grid ``sb3-vs-sbx`` ran: the SB3 runs (their final
    evaluation, at :data:`SB3_VS_SBX_STEPS`) and the standard grid's SBX runs read at the same
    point of their learning curves; held-out success rate and mean return, IQM [95 % CI]
    (:func:`agents.rl.sweep_report.score_table`, the report's statistics)."""
    from agents.rl.sweep import grid_jobs
    from agents.rl.sweep_report import budget_scores, score_table

    base = root / SWEEP_ROOT
    grid_file = base / SB3_VS_SBX / "sweep.json"
    if not grid_file.is_file():
        return []
    jobs = grid_jobs(json.loads(grid_file.read_text()))
    scores = [s for s in budget_scores("steps", SB3_VS_SBX_STEPS) if s.metric != "rms_error_median"]
    rows = []
    for algo, seeds in jobs.items():
        arms = {
            "SB3 (torch)": _complete([base / SB3_VS_SBX / algo / f"s{s}" for s in seeds]),
            "SBX (JAX)": _complete(sorted((base / FIRST / f"sbx_{algo}").glob("s*"))),
        }
        for backend, results in arms.items():
            cells = {
                r["metric"]: r for r in score_table({backend: results}, scores=scores, reps=reps)
            }
            rows.append({"algo": algo, "backend": backend, "runs": len(results), "cells": cells})
    return rows


def sb3_vs_sbx_block(root: Path) -> str:
    """The table of ``docs/rl.md``'s SBX section: :func:`sb3_vs_sbx_rows`."""
    from agents.rl.sweep_report import ci_cell

    rows = sb3_vs_sbx_rows(root)
    if not rows:
        return f"*No SB3 runs are committed yet under `{SWEEP_ROOT}/{SB3_VS_SBX}/`.*"
    lines = [
        f"*From the committed results of `{SWEEP_ROOT}/{SB3_VS_SBX}/` (SB3) and "
        f"`{SWEEP_ROOT}/{FIRST}/` (SBX, read at {SB3_VS_SBX_STEPS:,} env-steps of its learning "
        f"curves), by `{REGENERATE}`: held-out evaluation (8 starts of 30 s), IQM over runs "
        "[95 % stratified-bootstrap CI, 50,000 resamples].*",
        "",
        f"| algorithm | back-end | runs | held-out success at {SB3_VS_SBX_STEPS:,} env-steps "
        "| held-out return |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        c = r["cells"]
        lines.append(
            f"| {r['algo']} | {r['backend']} | {r['runs']} | {ci_cell(c['success_rate'])} | "
            f"{ci_cell(c['mean_return'])} |"
        )
    return "\n".join(lines)


def _no_files(root: Path) -> list[str]:
    return []


def _nothing(root: Path) -> None:
    return None


RESULTS_TABLES: dict[str, ResultsTable] = {
    "rl-sweep": ResultsTable(block=block, stale=stale, write=write),
    "readme-sweep": ResultsTable(block=readme_block, stale=stale, write=write),
    "sweep-cost": ResultsTable(block=cost_block, stale=_no_files, write=_nothing),
    "rl-sb3-vs-sbx": ResultsTable(block=sb3_vs_sbx_block, stale=_no_files, write=_nothing),
}
