"""Wall time of the commands a user waits for: ``pendubot compare``, ``robustness``, ``roa``
and the README's test command, optionally against another checkout in the same run.

Each command runs as a whole process (``sys.executable -m agents.cli ...`` or ``-m pytest``),
into a fresh temporary directory, ``--repeat`` times; the table gives the median and the
range. With ``--tree DIR`` every command also runs against the checkout DIR (its packages
first on ``PYTHONPATH``), alternating with this one, so that a change of the machine's load
hits both alike and the ratio is fair. Pin it to one core for the command rows; the test
suite row is what a newcomer sees, on whatever cores the machine has::

    taskset -c 0 python -m benchmarks.bench_commands [--only compare roa] [--repeat 3]
    python -m benchmarks.bench_commands --only tests --tree /path/to/old/checkout

Each row also gives the CPU seconds of the process and its children (what a busy machine
changes least: the wall clock of a process that shares its core grows, its CPU time
hardly) and the load average when its first run started. ``--merge`` keeps the rows of the
commands not measured this time from the ``--json`` file (each row carries its own date,
commit and load), so that the commands can be measured in separate sessions.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.provenance import ROOT, provenance, write_results

#: name -> (arguments after the interpreter, what it measures)
COMMANDS: dict[str, tuple[list[str], str]] = {
    "compare": (
        ["-m", "agents.cli", "compare", "--out", "{out}"],
        "every controller and shipped agent",
    ),
    "robustness": (["-m", "agents.cli", "robustness", "--out", "{out}"], "the default sweep"),
    "roa": (["-m", "agents.cli", "roa", "--out", "{out}"], "the controllers' 41 x 41 maps"),
    "tests": (["-m", "pytest", "-q", "-p", "no:cacheprovider"], "the README's test command"),
}


def _children_cpu() -> float:
    """CPU seconds (user + system) of the waited-for child processes so far."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run_once(name: str, tree: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one run of command ``name`` against the checkout ``tree``
    (the CPU time of the process and its children: the test workers too)."""
    args, _ = COMMANDS[name]
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy")
    with tempfile.TemporaryDirectory() as tmp:
        argv = [a.replace("{out}", str(Path(tmp) / "out")) for a in args]
        cwd = tree if name == "tests" else Path(tmp)
        t0, c0 = time.perf_counter(), _children_cpu()
        res = subprocess.run([sys.executable, *argv], cwd=cwd, env=env, capture_output=True)
        seconds, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if res.returncode != 0:
        tail = res.stdout.decode()[-400:] + res.stderr.decode()[-400:]
        raise SystemExit(f"{name} against {tree} exited {res.returncode}:\n{tail}")
    return seconds, cpu


def measure(names: list[str], trees: dict[str, Path], repeat: int) -> list[dict[str, Any]]:
    """``repeat`` alternating runs of each command against each tree."""
    rows = []
    for name in names:
        times: dict[str, list[tuple[float, float]]] = {label: [] for label in trees}
        load = round(os.getloadavg()[0], 2)
        for _ in range(repeat):
            for label, tree in trees.items():
                times[label].append(run_once(name, tree))
        for label, ts in times.items():
            wall = [t for t, _ in ts]
            rows.append(
                {
                    "command": name, "tree": label, "runs": len(ts),
                    "median_s": statistics.median(wall), "min_s": min(wall), "max_s": max(wall),
                    "cpu_s": statistics.median(c for _, c in ts), "load_average": load,
                }
            )  # fmt: skip
    return rows


def merged_rows(path: Path, rows: list[dict[str, Any]], prov: dict[str, Any]) -> list[Any]:
    """``rows`` (stamped with ``prov``'s date, commit and CPU affinity) after the rows of
    ``path`` for the commands not in ``rows``."""
    stamp = {k: prov[k] for k in ("date", "commit", "cpu_affinity")}
    new = [{**r, **stamp} for r in rows]
    if not path.is_file():
        return new
    measured = {r["command"] for r in rows}
    old = json.loads(path.read_text()).get("rows", [])
    return [r for r in old if r["command"] not in measured] + new


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as Markdown."""
    lines = [
        "| command | what | tree | median s | min-max s | CPU s | load |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        what = COMMANDS[r["command"]][1]
        lines.append(
            f"| {r['command']} | {what} | {r['tree']} | {r['median_s']:.1f} | "
            f"{r['min_s']:.1f}-{r['max_s']:.1f} | {r.get('cpu_s', float('nan')):.1f} | "
            f"{r.get('load_average', float('nan')):.2f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", choices=sorted(COMMANDS), default=list(COMMANDS))
    parser.add_argument("--repeat", type=int, default=1, help="runs of each command (1)")
    parser.add_argument("--tree", type=Path, default=None, help="another checkout to compare")
    parser.add_argument("--json", type=Path, default=None, help="write the rows here")
    parser.add_argument(
        "--merge", action="store_true", help="keep the --json file's rows of other commands"
    )
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    trees = {"this": ROOT}
    if args.tree is not None:
        if not (args.tree / "agents").is_dir():
            parser.error(f"--tree {args.tree} is not a checkout of this repository")
        trees["other"] = args.tree.resolve()
    rows = measure(args.only, trees, args.repeat)
    print(table(rows))
    if args.json is not None:
        other = {"other_tree": str(trees["other"])} if "other" in trees else {}
        command = "python -m benchmarks.bench_commands " + " ".join(sys.argv[1:])
        prov = provenance(command)
        if args.merge:
            rows = merged_rows(args.json, rows, prov)
        write_results(args.json, {"provenance": prov, **other, "rows": rows})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
