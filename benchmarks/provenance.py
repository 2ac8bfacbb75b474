"""Provenance and results writing: the one leaf module every benchmark imports.

A measurement is stamped before it starts with :func:`provenance` (date, commit, command, CPU
affinity, load, CPU kind, library versions: the code that runs is the code at that moment),
and written with :func:`write_results` (JSON) or :func:`write_text`, atomically: a temporary
file beside the target, renamed onto it, so an interrupted run leaves the old file whole.

Standard library only, and no import of any other benchmark: the table modules and the
benchmarks all import this one, it imports none of them.
"""

from __future__ import annotations

import datetime
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

__all__ = [
    "ROOT",
    "cpu_description",
    "module_command",
    "module_env",
    "provenance",
    "versions",
    "write_results",
    "write_text",
]

#: the repository (the checkout this package is in)
ROOT = Path(__file__).resolve().parents[1]

#: the libraries that decide a measurement's floating point
VERSIONED = ("numpy", "numba", "torch", "stable-baselines3")


def provenance(command: str) -> dict[str, Any]:
    """Date, commit (``+dirty`` if tracked files differ from it), ``command``, the CPU
    affinity and the load, the CPU's kind and the libraries' versions, taken before a
    measurement (the code that runs is the code at that moment)."""
    commit = _git("rev-parse", "--short", "HEAD")
    if _git("status", "--porcelain", "--untracked-files=no"):
        commit += "+dirty"
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
        "commit": commit,
        "command": command,
        "cpu_affinity": sorted(os.sched_getaffinity(0)),
        "load_average": round(os.getloadavg()[0], 2),
        "cpu": cpu_description(),
        "versions": versions(),
    }


def _git(*args: str) -> str:
    try:
        out = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    except OSError:  # no git
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 else "unknown"


def cpu_description(text: str | None = None) -> str:
    """The CPU's model name and its widest vector extension (``/proc/cpuinfo``), e.g.
    ``"Intel(R) Xeon(R) Processor, AVX-512"``: RL runs and chaotic closed loops round
    differently on AVX2 and AVX-512 machines (numpy, OpenBLAS and torch pick their kernels by
    CPU), so a result is reproduced to the digit only on the same kind. ``text``: the
    contents of ``/proc/cpuinfo`` (default: read it)."""
    if text is None:
        try:
            text = Path("/proc/cpuinfo").read_text()
        except OSError:
            return "unknown"
    model = re.search(r"^model name\s*:\s*(.+)$", text, re.MULTILINE)
    flags = re.search(r"^flags\s*:\s*(.+)$", text, re.MULTILINE)
    have = set(flags.group(1).split()) if flags else set()
    isa = "AVX-512" if "avx512f" in have else "AVX2" if "avx2" in have else "no AVX2"
    return f"{model.group(1).strip() if model else 'unknown'}, {isa}"


def versions() -> dict[str, str]:
    """The installed versions of :data:`VERSIONED` (those installed)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in VERSIONED:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out


def write_text(path: Path, text: str) -> None:
    """``text`` into ``path``, atomically (a temporary file beside it, renamed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def write_results(path: Path, data: dict[str, Any]) -> None:
    """``data`` as strict JSON (no NaN or inf) into ``path``, atomically."""
    write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


def module_command(module: str, *args: str) -> list[str]:
    """The argv that runs the benchmark ``benchmarks.MODULE`` with ``args`` in a child
    process (this interpreter); pass ``env=module_env()`` so that it finds this package
    from any working directory."""
    return [sys.executable, "-m", f"benchmarks.{module}", *args]


def module_env() -> dict[str, str]:
    """This process's environment with the repository first on ``PYTHONPATH``."""
    path = os.environ.get("PYTHONPATH")
    return dict(os.environ, PYTHONPATH=str(ROOT) + (os.pathsep + path if path else ""))
