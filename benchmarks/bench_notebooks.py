"""Run time of each notebook of ``notebooks/``: quick mode alone, quick mode inside the whole
test suite, and full mode; the numbers of ``docs/notebooks.md``.

::

    taskset -c 1 python -m benchmarks.bench_notebooks [--columns quick suite full] [--out FILE]

``quick``: each notebook executed top to bottom by nbclient in a fresh ``python3`` kernel with
``PENDUBOT_NOTEBOOK_QUICK=1`` and a temporary working directory, as ``tests/test_notebooks.py``
does (about 1 min for the three). ``suite``: the whole test suite (``python -m pytest -q
--durations=0``, about 6 min on one core), keeping the duration of each notebook's
``test_runs_in_quick_mode`` (the kernel shares the machine with the tests before it). ``full``:
the same execution as ``quick`` without the switch (about 10-20 min: notebook 03 trains a PPO
agent and scores every policy on the suite).

Wall seconds; kernel start and imports included. The results file keeps each column with its
own provenance (date, commit, command); a run replaces the columns it measured and keeps the
others, so the columns can be measured at different times. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.provenance import ROOT, provenance, write_results

NOTEBOOK_DIR = ROOT / "notebooks"
RESULTS = "benchmarks/results/bench_notebooks/results.json"
COLUMNS = ("quick", "suite", "full")
#: the test of tests/test_notebooks.py that executes a notebook in quick mode
_DURATION = re.compile(r"^\s*([0-9.]+)s call\s+\S*test_runs_in_quick_mode\[(\S+?\.ipynb)\]")


def execute(path: Path, quick: bool) -> float:
    """Wall seconds to execute ``path`` in a fresh kernel (quick mode if ``quick``)."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", MPLBACKEND="Agg")
    env.pop("PENDUBOT_NOTEBOOK_QUICK", None)
    if quick:
        env["PENDUBOT_NOTEBOOK_QUICK"] = "1"
    with tempfile.TemporaryDirectory() as tmp:
        client = NotebookClient(nb, timeout=3600, kernel_name="python3",
                                resources={"metadata": {"path": tmp}})  # fmt: skip
        t0 = time.perf_counter()
        client.execute(env=env)
        return time.perf_counter() - t0


def suite_durations() -> tuple[dict[str, float], str]:
    """The whole test suite: each notebook test's duration and pytest's summary line."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--durations=0"]
    out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError("the test suite failed:\n" + out.stdout[-2000:])
    found = {}
    for line in out.stdout.splitlines():
        m = _DURATION.match(line)
        if m:
            found[m.group(2)] = float(m.group(1))
    lines = [ln for ln in out.stdout.splitlines() if ln.strip()]
    return found, lines[-1].strip("= ") if lines else ""


def table(res: dict[str, Any]) -> str:
    """The Markdown table of a results file (``-``: a column not measured)."""
    cols = res["columns"]
    names = sorted({nb for c in cols.values() for nb in c["seconds"]})
    lines = [
        "| notebook | quick, alone (s wall) | quick, in the whole suite (s wall) "
        "| full mode (s wall) |",
        "|---|---|---|---|",
    ]
    for nb in names:
        cells = []
        for c in COLUMNS:
            v = cols.get(c, {}).get("seconds", {}).get(nb)
            cells.append("-" if v is None else f"{v:.1f}")
        lines.append(f"| {nb.split('_')[0]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--columns", nargs="+", choices=COLUMNS, default=list(COLUMNS))
    ap.add_argument("--out", type=Path, default=ROOT / RESULTS, help="the results file")
    args = ap.parse_args(argv)
    notebooks = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
    if not notebooks:
        ap.error(f"no notebooks in {NOTEBOOK_DIR}")
    res: dict[str, Any] = {"columns": {}}
    if args.out.is_file():
        res = json.loads(args.out.read_text())
    for col in COLUMNS:
        if col not in args.columns:
            continue
        prov = provenance(f"python -m benchmarks.bench_notebooks --columns {col}")
        t0 = time.perf_counter()
        summary = None
        if col == "suite":
            seconds, summary = suite_durations()
            print(f"suite: {summary}", flush=True)
            missing = {p.name for p in notebooks} - set(seconds)
            if missing:
                raise RuntimeError(f"no duration for {sorted(missing)} in the suite's output")
        else:
            seconds = {}
            for p in notebooks:
                seconds[p.name] = round(execute(p, quick=col == "quick"), 1)
                print(f"{col}: {p.name} {seconds[p.name]:.1f} s", flush=True)
        prov["wall_seconds"] = round(time.perf_counter() - t0, 1)
        res["columns"][col] = {"provenance": prov, "seconds": seconds}
        if summary is not None:
            res["columns"][col]["pytest"] = summary
        res["provenance"] = res["columns"].get("quick", {}).get("provenance", prov)
        write_results(args.out, res)  # after each column
    print(table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
