"""The generated tables of ``docs/robustness.md``: ``pendubot robustness``'s sweep of the
controllers and the memory of long runs (slow: rendered from their committed results files)."""

from __future__ import annotations

import re
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.provenance import provenance, write_results
from benchmarks.tables.common import SlowTable, script_measure, script_table

# --- pendubot robustness (sweep v1, the controllers, about 2 min)
ROBUSTNESS_RESULTS = "benchmarks/results/robustness/scores.json"
ROBUSTNESS_COMMAND = "python -m agents.cli robustness --no-progress --policy CONTROLLERS --out DIR"


def measure_robustness(root: Path) -> None:
    """``pendubot robustness`` on the controllers; keeps the score table."""
    from agents.cli import main as pendubot
    from agents.policies.registry import POLICY_NAMES

    prov = provenance(ROBUSTNESS_COMMAND)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rob"
        argv = ["robustness", "--no-progress", "--policy", *POLICY_NAMES, "--out", str(out)]
        if pendubot(argv) != 0:
            raise RuntimeError("pendubot robustness failed")
        text = (out / "robustness.md").read_text()
    prov["wall_seconds"] = round(time.perf_counter() - t0, 1)
    start = text.index("| axis | levels |")
    table = text[start : text.index("\n\n", start)].splitlines()
    worst: dict[str, list[str]] = {}  # axis -> its "worst RMS per level" table
    for m in re.finditer(r"^### (\S+) \(.*?\n\n((?:\|.*\n)+)", text, re.MULTILINE):
        worst[m.group(1)] = m.group(2).splitlines()
    write_results(
        root / ROBUSTNESS_RESULTS, {"provenance": prov, "table": table, "worst_rms": worst}
    )


def robustness_scores(res: dict[str, Any]) -> str:
    """Score per axis and policy (the sweep's table)."""
    return "\n".join(res["table"])


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def robustness_worst(res: dict[str, Any]) -> str:
    """The expert's and block control's worst steady-state RMS error per level, every axis
    (``✗``: the level does not track)."""
    lines = ["| axis | policy | worst steady-state RMS error per level (rad) |", "|---|---|---|"]
    for axis, tab in res["worst_rms"].items():
        head = _cells(tab[0])
        for policy in ("expert", "block-control"):
            col = head.index(policy)
            per = [f"{_cells(r)[0]}: {_cells(r)[col]}" for r in tab[2:]]
            lines.append(f"| {axis} | {policy} | " + ", ".join(per) + " |")
    return "\n".join(lines)


# --- benchmarks/bench_memory.py (about 1 min each)
MEMORY_BARE_RESULTS = "benchmarks/results/bench_memory/bare.json"
MEMORY_WRAPPED_RESULTS = "benchmarks/results/bench_memory/wrapped.json"
measure_memory_bare = script_measure("bench_memory", (), MEMORY_BARE_RESULTS)
measure_memory_wrapped = script_measure(
    "bench_memory",
    ("--wrapped", "--steps", "200000", "--every", "20000"),
    MEMORY_WRAPPED_RESULTS,
)


SLOW_TABLES: dict[str, SlowTable] = {
    "robustness-scores": SlowTable(ROBUSTNESS_RESULTS, robustness_scores, measure_robustness),
    "robustness-worst": SlowTable(ROBUSTNESS_RESULTS, robustness_worst, measure_robustness),
    "robustness-memory-bare": SlowTable(
        MEMORY_BARE_RESULTS,
        script_table,
        measure_memory_bare,
        pending="about 1 min: 1e6 random-action steps",
    ),
    "robustness-memory-wrapped": SlowTable(
        MEMORY_WRAPPED_RESULTS,
        script_table,
        measure_memory_wrapped,
        pending="about 1 min: 200 000 steps through the wrapper stack",
    ),
}
