"""What the table modules share: the slow tables' block (:class:`SlowTable`), its provenance
line, the number formats of the cells and the measures that run a benchmark script.

A slow table is rendered from a results file committed under ``benchmarks/results/`` that
holds its data and its provenance (date, commit, command); ``--slow`` re-measures it
(minutes to an hour, a quiet machine), every other run re-renders it from the file, and
``--check`` checks the block's provenance line and that it is the file's rendering.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.provenance import module_command, module_env, provenance, write_results

#: the command that regenerates the docs' tables (the blocks' markers name it)
REGENERATE = "python -m benchmarks.regenerate_docs"


def num(v: float, sig: int) -> str:
    """``v`` to ``sig`` significant digits, small numbers as ``-2.5675e-4``, zero as ``0``."""
    if v == 0.0:
        return "0"
    if abs(v) < 1e-2:
        mant, exp = f"{v:.{sig - 1}e}".split("e")
        return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"
    return f"{v:.{sig}g}"


def cell(v: Any, spec: str = ".3g") -> str:
    """A table cell: ``-`` for None and NaN, ``inf``, strings as they are, numbers to
    ``spec`` (``.Ng``: :func:`num`'s ``N`` significant digits)."""
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    v = float(v)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf"
    if spec.endswith("g"):  # significant digits, small numbers as 1.98e-4
        return num(v, int(spec[1:-1]))
    return f"{v:{spec}}"


PROVENANCE = re.compile(
    r"^\*Measured (\d{4}-\d{2}-\d{2}) at commit ([0-9a-f]{7,40}(?:\+dirty)?) by "
    r"`([^`\n]+)`(?:; [^*\n]+)?\.\*$"
)


#: the first line of a slow block whose results were never measured (no numbers follow it)
PENDING = re.compile(rf"^\*Not yet regenerated: `{re.escape(REGENERATE)} --slow "
                     r"--only [a-z0-9-]+` measures it \([^*\n]+\)\.\*$")  # fmt: skip


def pending_line(name: str, cost: str) -> str:
    """The whole block of a slow table not yet measured: the command and its cost."""
    return f"*Not yet regenerated: `{REGENERATE} --slow --only {name}` measures it ({cost}).*"


def provenance_line(prov: dict[str, Any]) -> str:
    """The first line of a slow block: ``*Measured DATE at commit C by `CMD`; NOTE.*``."""
    note = f"; {prov['note']}" if prov.get("note") else ""
    if prov.get("wall_seconds") is not None:
        note += f"; {prov['wall_seconds']:.0f} s wall"
    return f"*Measured {prov['date']} at commit {prov['commit']} by `{prov['command']}`{note}.*"


@dataclass(frozen=True)
class SlowTable:
    """A table rendered from a committed results file (``results``, with its provenance in
    ``provenance`` or under the key ``"provenance"``), re-measured by ``measure`` (the file
    its block stands in is :data:`benchmarks.regenerate_docs.WHERE`'s)."""

    results: str
    render: Callable[[dict[str, Any]], str]
    measure: Callable[[Path], None]
    provenance: str | None = None
    #: if set, a missing results file is not an error: the block then says that the table is
    #: not yet regenerated and what measuring it costs (this text)
    pending: str | None = None
    #: the provenance from the data, if not ``data["provenance"]``
    provenance_of: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    #: with ``pending``: whether a results file holds any measurement yet
    is_measured: Callable[[dict[str, Any]], bool] | None = None

    def load(self, root: Path) -> tuple[dict[str, Any], dict[str, Any]]:
        path = root / self.results
        if not path.is_file():
            raise ValueError(f"{self.results} does not exist (measure it with --slow)")
        data: dict[str, Any] = json.loads(path.read_text())
        if self.provenance is not None:
            prov = json.loads((root / self.provenance).read_text())
        elif self.provenance_of is not None:
            prov = self.provenance_of(data)
        else:
            prov = data["provenance"]
        return data, prov

    def block(self, root: Path, name: str) -> str:
        if self.pending is not None and not (root / self.results).is_file():
            return pending_line(name, self.pending)
        if self.pending is not None and self.is_measured is not None:
            data = json.loads((root / self.results).read_text())
            if not self.is_measured(data):
                return pending_line(name, self.pending)
        data, prov = self.load(root)
        return provenance_line(prov) + "\n\n" + self.render(data)


def span_note(what: str, stages: list[dict[str, Any]]) -> str:
    """``WHAT measured DATES at commit(s) C, load average L at the start of each, ...``: the
    span of several measurements' provenances."""
    dates = sorted(p["date"] for p in stages)
    commits = list(dict.fromkeys(p["commit"] for p in stages))
    loads = [p["load_average"] for p in stages]
    span = dates[0] if dates[0] == dates[-1] else f"{dates[0]} to {dates[-1]}"
    lo, hi = f"{min(loads):.1f}", f"{max(loads):.1f}"
    return (f"{what} measured {span} at commit{'s' if len(commits) > 1 else ''} "
            f"{', '.join(commits)}, load average {lo if lo == hi else f'{lo}-{hi}'} at the start "
            "of each, on a shared, noisy machine")  # fmt: skip


# --- benchmarks that print a Markdown table or write a results file (speed: a quiet machine)
def script_measure(module: str, args: tuple[str, ...], rel: str) -> Callable[[Path], None]:
    """Run ``python -m benchmarks.MODULE ARGS`` and keep the first Markdown table it prints
    (and the lines before it, which state the machine) in ``rel`` with the provenance."""

    def measure(root: Path) -> None:
        prov = provenance(" ".join(["python", "-m", f"benchmarks.{module}", *args]))
        t0 = time.perf_counter()
        out = subprocess.run(module_command(module, *args), env=module_env(), check=True,
                             capture_output=True, text=True).stdout  # fmt: skip
        prov["wall_seconds"] = round(time.perf_counter() - t0, 1)
        lines = out.splitlines()
        start = next(i for i, ln in enumerate(lines) if ln.startswith("|"))
        end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")),
                   len(lines))  # fmt: skip
        prov["note"] = "; ".join(ln.strip() for ln in lines[:start] if ln.strip())
        write_results(root / rel, {"provenance": prov, "table": lines[start:end]})

    measure.__name__ = f"measure_{module}"
    return measure


def json_script_measure(module: str, args: tuple[str, ...], rel: str) -> Callable[[Path], None]:
    """Run ``python -m benchmarks.MODULE ARGS --json REL`` in ``root``: the benchmark writes
    its results with their provenance (:func:`benchmarks.provenance.provenance`) into ``REL``."""

    def measure(root: Path) -> None:
        subprocess.run(module_command(module, *args, "--json", rel), env=module_env(),
                       check=True, cwd=root)  # fmt: skip

    measure.__name__ = f"measure_{module}"
    return measure


def script_table(res: dict[str, Any]) -> str:
    """The table a benchmark script printed."""
    return "\n".join(res["table"])


def run_module(module: str, *args: str, cwd: Path | None = None) -> None:
    """``python -m benchmarks.MODULE ARGS`` in a child process; an error if it fails."""
    subprocess.run(module_command(module, *args), env=module_env(), check=True, cwd=cwd)


@dataclass(frozen=True)
class ResultsTable:
    """A block rendered on every run from committed results and the files derived from them
    (a report with a figure): ``stale(root)`` says what of the derived files no longer
    matches the results (``--check`` fails on it), ``write(root)`` rewrites them (any other
    run does when they are stale), ``block(root)`` is the block's text."""

    block: Callable[[Path], str]
    stale: Callable[[Path], list[str]]
    write: Callable[[Path], None]
