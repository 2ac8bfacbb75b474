"""The generated tables of ``docs/notebooks.md``: the notebooks' run times (slow: rendered
from ``benchmarks/bench_notebooks.py``'s committed results)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from benchmarks.tables.common import SlowTable, run_module

# --- benchmarks/bench_notebooks.py (quick ~1 min, the whole suite ~6 min, full ~15 min)
NOTEBOOKS_RESULTS = "benchmarks/results/bench_notebooks/results.json"


def measure_notebooks(root: Path) -> None:
    """Every column of ``bench_notebooks.py`` (about 25 min on one core)."""
    run_module("bench_notebooks", "--out", str(root / NOTEBOOKS_RESULTS))


def notebooks_runtime(res: dict[str, Any]) -> str:
    """The notebooks' run times; each column's own provenance below the table."""
    from benchmarks.bench_notebooks import COLUMNS, table

    lines = [table(res), ""]
    titles = {"quick": "quick, alone", "suite": "quick, in the whole suite", "full": "full mode"}
    for col in COLUMNS:
        if col in res["columns"]:
            p = res["columns"][col]["provenance"]
            lines.append(f"* {titles[col]}: {p['date']}, commit {p['commit']}, `{p['command']}`, "
                         f"load average {p['load_average']}, "
                         f"{p['wall_seconds']:.0f} s wall.")  # fmt: skip
        else:
            lines.append(f"* {titles[col]}: not measured (`python -m benchmarks.bench_notebooks "
                         f"--columns {col}`).")  # fmt: skip
    return "\n".join(lines)


SLOW_TABLES: dict[str, SlowTable] = {
    "notebooks-runtime": SlowTable(NOTEBOOKS_RESULTS, notebooks_runtime, measure_notebooks),
}
