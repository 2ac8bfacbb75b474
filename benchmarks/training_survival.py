"""How long do the training episodes of a sweep's runs last? Per algorithm and per bin of
env-steps: the share of training episodes that reach the time limit, the share that end by
each termination (link 2's bound ``q2_bound``, link 1's bound ``q1_bound``), and the mean
episode return, next to the deterministic held-out evaluation's share of falls at the end
of the bin (``eval_curve.json``).

It reads each complete run's ``monitor.csv`` (SB3's ``VecMonitor`` file: one row per
finished training episode, with the env's ``termination_reason``) and ``eval_curve.json``,
and takes the median over seeds with the range. The training episodes are sampled with the
algorithm's exploration, the evaluation's are deterministic and three times longer (30 s
against 10 s), so the two columns answer different questions: does the learner still fall
while it explores, and does its greedy policy hold for the full evaluation episode
(docs/rl.md, "Why the off-policy agents fall")::

    python -m benchmarks.training_survival --sweep benchmarks/results/sweep/standard \\
        [--algos ppo,sbx_sac] [--bin 100000] [--until 1000000] [--json FILE]

``monitor.csv`` is not committed (the sweep directory keeps only its small result files),
so the JSON written by ``--json`` is the record.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from pathlib import Path
from typing import Any

from benchmarks.provenance import provenance, write_results

#: the termination reasons of ``info["termination_reason"]`` reported as columns
REASONS = ("q2_bound", "q1_bound")


def read_monitor(path: Path) -> list[tuple[int, int, float, str]]:
    """``(env_steps_at_end, length, return, termination_reason)`` per training episode of a
    ``monitor.csv`` (its first line is VecMonitor's JSON header), in the order written."""
    lines = path.read_text().splitlines()[1:]
    out: list[tuple[int, int, float, str]] = []
    steps = 0
    for row in csv.DictReader(lines):
        length = int(row["l"])
        steps += length
        out.append((steps, length, float(row["r"]), row.get("termination_reason", "")))
    return out


def bin_run(
    episodes: list[tuple[int, int, float, str]], curve: list[dict[str, Any]], width: int
) -> dict[int, dict[str, float]]:
    """Per bin ``[b width, (b + 1) width)`` of env-steps: the shares of episodes truncated at
    the time limit (reason ``""``) and ending by each of :data:`REASONS`, the mean return,
    and the held-out evaluation's ``terminated_rate`` at the last evaluation inside the bin."""
    bins: dict[int, list[tuple[int, int, float, str]]] = {}
    for ep in episodes:
        bins.setdefault((ep[0] - 1) // width, []).append(ep)
    out: dict[int, dict[str, float]] = {}
    for b, eps in sorted(bins.items()):
        n = len(eps)
        row = {
            "episodes": float(n),
            "time_limit": sum(e[3] == "" for e in eps) / n,
            "mean_return": sum(e[2] for e in eps) / n,
        }
        for reason in REASONS:
            row[reason] = sum(e[3] == reason for e in eps) / n
        inside = [c for c in curve if b * width < c["env_steps"] <= (b + 1) * width]
        if inside:
            row["eval_fell"] = float(inside[-1]["terminated_rate"])
        out[b] = row
    return out


def complete_runs(sweep: Path, algo: str) -> list[Path]:
    """The seed directories of ``algo`` under ``sweep`` with a ``result.json`` (finished)."""
    return sorted(p.parent for p in (sweep / algo).glob("s*/result.json"))


def summarise(runs: list[dict[int, dict[str, float]]]) -> list[dict[str, Any]]:
    """Median and range over the runs, per bin that every run reached."""
    common = set.intersection(*(set(r) for r in runs)) if runs else set()
    rows = []
    for b in sorted(common):
        row: dict[str, Any] = {"bin": b, "seeds": len(runs)}
        for key in ("time_limit", *REASONS, "mean_return", "eval_fell"):
            vals = [r[b][key] for r in runs if key in r[b]]
            if vals:
                row[key] = {"median": statistics.median(vals), "min": min(vals), "max": max(vals)}
        rows.append(row)
    return rows


def _cell(stat: dict[str, float] | None, fmt: str) -> str:
    if stat is None:
        return "-"
    return f"{stat['median']:{fmt}} [{stat['min']:{fmt}}, {stat['max']:{fmt}}]"


def table(results: dict[str, list[dict[str, Any]]], width: int) -> str:
    """The Markdown table: one row per algorithm and bin, median [min, max] over seeds."""
    lines = [
        "| algorithm | env-steps | seeds | reach the time limit | end at q2_bound | "
        "end at q1_bound | mean return | evaluation: fell |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for algo, rows in results.items():
        for r in rows:
            span = f"{r['bin'] * width / 1e6:g}-{(r['bin'] + 1) * width / 1e6:g} M"
            lines.append(
                f"| {algo} | {span} | {r['seeds']} | {_cell(r.get('time_limit'), '.2f')} | "
                f"{_cell(r.get('q2_bound'), '.2f')} | {_cell(r.get('q1_bound'), '.2f')} | "
                f"{_cell(r.get('mean_return'), '.0f')} | {_cell(r.get('eval_fell'), '.2f')} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", type=Path, required=True, help="a pendubot sweep directory")
    parser.add_argument("--algos", default=None, help="comma-separated (default: the sweep's)")
    parser.add_argument("--bin", type=int, default=100_000, help="env-steps per row")
    parser.add_argument("--until", type=int, default=None, help="last env-step shown")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.bin <= 0:
        parser.error(f"--bin: a positive number of env-steps, got {args.bin}")
    if args.until is not None and args.until < args.bin:
        parser.error(f"--until: at least one bin ({args.bin} env-steps), got {args.until}")
    grid = args.sweep / "sweep.json"
    if not grid.is_file():
        parser.error(f"--sweep: {args.sweep} is not a sweep directory (no sweep.json)")
    listed = json.loads(grid.read_text())["algos"]
    algos = listed if args.algos is None else [a for a in args.algos.split(",") if a]
    unknown = sorted(set(algos) - set(listed))
    if unknown:
        parser.error(f"--algos: {unknown} are not in {grid} (it lists {listed})")
    prov = provenance("python -m benchmarks.training_survival " + " ".join(sys.argv[1:]))
    results: dict[str, list[dict[str, Any]]] = {}
    for algo in algos:
        runs = []
        for run in complete_runs(args.sweep, algo):
            curve = json.loads((run / "eval_curve.json").read_text())
            runs.append(bin_run(read_monitor(run / "monitor.csv"), curve, args.bin))
        if runs:
            rows = summarise(runs)
            results[algo] = [
                r for r in rows if args.until is None or r["bin"] * args.bin < args.until
            ]
    print(table(results, args.bin))
    if args.json is not None:
        write_results(args.json, {"provenance": prov, "bin": args.bin, "algos": results})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
