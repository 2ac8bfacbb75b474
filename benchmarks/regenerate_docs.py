"""Regenerate the measured tables of the docs from the code, so that they cannot drift.

A generated table stands between two markers in a Markdown file::

    <!-- BEGIN GENERATED expert-reproduce: python -m benchmarks.regenerate_docs -->
    | ... the table ... |
    <!-- END GENERATED expert-reproduce -->

This script recomputes every table it knows and rewrites what stands between its markers
(and the begin marker's command: the one that regenerates the block); the prose around them
is left alone. The tables are defined by the modules of :mod:`benchmarks.tables`, one per
page; :data:`WHERE` says which file each block stands in. Three kinds:

* :data:`TABLES`, cheap and deterministic (the manifold and gains, the paper's scenario
  through the expert, the RK4 substeps' accuracy, the reward's returns on prescribed
  trajectories; seconds each): recomputed on every run, so ``--check`` can run in CI; it
  exits 1, naming the stale tables, when a file differs.
* :data:`SLOW_TABLES`, measured in minutes to an hour (``pendubot compare``, the robustness
  sweep, the RL comparison, the region-of-attraction study, the speed benchmarks, the
  notebooks' run times, the RL runs of ``docs/rl.md``): rendered from a results file
  committed under ``benchmarks/results/`` that holds the data with the date, the commit and
  the command that measured it. The block's first line states them
  (``*Measured DATE at commit C by `CMD`.*``). ``--slow`` re-measures them (and rewrites the
  results files); any other run re-renders them from the committed files, and ``--check``
  checks that each block is the rendering of its file and that its provenance line is
  well-formed, without measuring anything. A table whose results were never measured (the
  RL runs: an hour each) is one line, ``*Not yet regenerated: `python -m
  benchmarks.regenerate_docs --slow --only NAME` measures it (COST).*``, and no numbers.
* :data:`RESULTS_TABLES`, rendered on every run from committed results that other commands
  produce over several sessions (the sweeps of ``benchmarks/results/sweep/``,
  :mod:`benchmarks.tables.sweep`), with the files derived from them (the sweep's report and
  its figure, seconds to compute): a run rewrites those when they are not of the committed
  results, ``--check`` exits 1 naming them. Without results the block says so.

    python -m benchmarks.regenerate_docs                 # rewrite the tables
    python -m benchmarks.regenerate_docs --check         # exit 1 if one is stale
    python -m benchmarks.regenerate_docs --only expert-discretisation --root DIR
    python -m benchmarks.regenerate_docs --check --only media   # the README's GIF and figure
    taskset -c 1 python -m benchmarks.regenerate_docs --slow --only roa-limits   # ~15 min
    taskset -c 1 python -m benchmarks.regenerate_docs --slow --only readme-compare \
        --only readme-robustness                          # compare + robustness, ~4 min
    taskset -c 0 python -m benchmarks.regenerate_docs --slow --only performance-vector \
        --only performance-step-profile --only performance-cold-start  # the speed, ~4 min
    taskset -c 1 python -m benchmarks.regenerate_docs --slow --only rl-v2-prototypes  # ~1 h

The README's media (the GIF of the expert and the shipped PPO, the RL comparison's figure) are
made by :mod:`benchmarks.make_media`, which stamps them with a hash of their inputs; this
script checks that stamp (``--check``: exit 1 if an input changed since) and, in a run that
is not ``--check``, regenerates stale media (about a minute).

``--slow`` without ``--only`` re-measures everything (several hours: the RL comparison and
the RL runs of ``docs/rl.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from benchmarks import make_media
from benchmarks.provenance import ROOT, module_env, write_text
from benchmarks.tables import (
    comparison,
    expert,
    notebooks,
    performance,
    readme,
    rl,
    robustness,
    sweep,
)
from benchmarks.tables.common import PENDING, PROVENANCE, REGENERATE, ResultsTable, SlowTable

#: name -> the function returning the table (cheap, recomputed on every run)
TABLES: dict[str, Callable[[], str]] = {
    **expert.TABLES,
    **performance.TABLES,
    **rl.TABLES,
}

#: name -> the slow table (``--slow`` re-measures each ``measure`` once)
SLOW_TABLES: dict[str, SlowTable] = {
    **readme.SLOW_TABLES,
    **comparison.SLOW_TABLES,
    **robustness.SLOW_TABLES,
    **performance.SLOW_TABLES,
    **notebooks.SLOW_TABLES,
    **rl.SLOW_TABLES,
}

#: name -> the table rendered from committed results on every run, with the files derived
#: from them (the sweep's report and figure: rewritten when stale, ``--check`` fails then)
RESULTS_TABLES: dict[str, ResultsTable] = {**sweep.RESULTS_TABLES}

#: name -> the file (relative to the repository) its block stands in: the one place to change
#: when a block moves to another page
WHERE: dict[str, str] = {
    "readme-compare": "README.md",
    "readme-rl": "README.md",
    "readme-sweep": "README.md",
    "readme-robustness": "README.md",
    "compare-controllers": "docs/comparison.md",
    "compare-agents": "docs/comparison.md",
    "roa-limits": "docs/comparison.md",
    "roa-grid": "docs/comparison.md",
    "roa-velocities": "docs/comparison.md",
    "roa-phases": "docs/comparison.md",
    "nlr-oscillation": "docs/comparison.md",
    "roa-timing": "docs/comparison.md",
    "expert-manifold": "docs/expert.md",
    "expert-gains": "docs/expert.md",
    "expert-reproduce": "docs/expert.md",
    "expert-discretisation": "docs/expert.md",
    "expert-discretisation-computed": "docs/expert.md",
    "expert-random-starts": "docs/expert.md",
    "notebooks-runtime": "docs/notebooks.md",
    "performance-substeps": "docs/performance.md",
    "performance-cold-start": "docs/performance.md",
    "performance-vector": "docs/performance.md",
    "performance-step-profile": "docs/performance.md",
    "performance-single-env": "docs/performance.md",
    "performance-expert": "docs/performance.md",
    "performance-commands": "docs/performance.md",
    "robustness-scores": "docs/robustness.md",
    "robustness-worst": "docs/robustness.md",
    "robustness-memory-bare": "docs/robustness.md",
    "robustness-memory-wrapped": "docs/robustness.md",
    "rl-returns-v1": "docs/rl-experiments.md",
    "rl-returns-v2": "docs/rl.md",
    "rl-comparison": "docs/rl.md",
    "rl-ppo-seeds": "docs/rl.md",
    "rl-bcppo-seeds": "docs/rl-experiments.md",
    "rl-residual-seeds": "docs/rl-experiments.md",
    "rl-comparison-v0": "docs/rl-experiments.md",
    "rl-v1-default": "docs/rl-experiments.md",
    "rl-v1-lin6": "docs/rl-experiments.md",
    "rl-v2-prototypes": "docs/rl-experiments.md",
    "rl-v2-lin6": "docs/rl-experiments.md",
    "rl-v2-tuned": "docs/rl-experiments.md",
    "rl-v2-stable": "docs/rl.md",
    "rl-v2-stable-seeds": "docs/rl-experiments.md",
    "rl-v2-history": "docs/rl-experiments.md",
    "rl-algo-speed": "docs/rl-experiments.md",
    "rl-bc-finetune": "docs/rl-experiments.md",
    "rl-residual-speed": "docs/rl-experiments.md",
    "rl-tune-trials": "docs/rl.md",
    "rl-tuned-vs-default": "docs/rl.md",
    "rl-sweep": "docs/rl.md",
    "sweep-cost": "docs/sweep.md",
    "rl-sb3-vs-sbx": "docs/rl.md",
    "rl-survival": "docs/rl.md",
    "rl-bc-plateau": "docs/rl.md",
    "rl-bc-dagger": "docs/rl.md",
    "rl-law": "docs/rl.md",
    "rl-law-seeds": "docs/rl.md",
}
assert WHERE.keys() == TABLES.keys() | SLOW_TABLES.keys() | RESULTS_TABLES.keys(), (
    "every table has one file"
)

#: ``--only media``: the README's GIF and figure (:mod:`benchmarks.make_media`), stale when
#: their inputs changed since their stamp; a run that is not ``--check`` regenerates them
MEDIA = "media"
assert not TABLES.keys() & SLOW_TABLES.keys(), "a table is cheap or slow"
assert not RESULTS_TABLES.keys() & (TABLES.keys() | SLOW_TABLES.keys()), "one kind each"


def marker_command(name: str) -> str:
    """The command the begin marker of the block ``name`` names: the one that regenerates
    it (for a slow table, that re-measures it)."""
    return REGENERATE if name not in SLOW_TABLES else f"{REGENERATE} --slow --only {name}"


def _block(name: str) -> re.Pattern[str]:
    return re.compile(
        rf"(<!-- BEGIN GENERATED {re.escape(name)}:[^\n]*-->\n)(.*?)(<!-- END GENERATED "
        rf"{re.escape(name)} -->)",
        re.DOTALL,
    )


def replace_block(text: str, name: str, table: str) -> str:
    """``text`` with the block ``name`` holding ``table`` under a begin marker naming
    :func:`marker_command`; ``ValueError`` if the markers are missing or appear more than
    once."""
    pattern = _block(name)
    found = pattern.findall(text)
    if len(found) != 1:
        raise ValueError(f"table {name!r}: expected one pair of markers, found {len(found)}")
    begin = f"<!-- BEGIN GENERATED {name}: {marker_command(name)} -->\n"
    return pattern.sub(lambda m: begin + table + "\n" + m.group(3), text)


# ------------------------------------------------------- the cheap tables' floating point
# The cheap tables are checked to the digit (``--check`` in CI), so they must not depend on
# the machine. Two libraries pick their floating-point code by CPU: numpy's ufunc loops
# (``sin``, ``cos``, ``exp``: AVX-512 versions where the CPU has it) and OpenBLAS's kernels
# (the small matrix products). Their AVX-512 versions round differently in the last bit, and
# where the closed loop chatters (the explicit super-twisting at dt 0.02) that bit grows to
# the third digit (3.956e-02 on an AVX2 machine, 3.974e-02 on an AVX-512 one). So the cheap
# tables are computed in a child process held to the AVX2 code on every x86 machine that has
# AVX2: numpy's AVX-512 targets disabled (``NPY_DISABLE_CPU_FEATURES``, only those this numpy
# dispatches and this CPU has, since numpy refuses others) and OpenBLAS's Haswell kernels
# (``OPENBLAS_CORETYPE``). The slow tables (speed, RL) run on the machine as it is.
_FP_PINNED = "PENDUBOT_DOCS_FP_PINNED"


def pinned_fp_env(environ: dict[str, str] | None = None) -> dict[str, str]:
    """``environ`` (default: this process's) with the floating point of the cheap tables
    held to numpy's and OpenBLAS's AVX2 code (only marked as such on a CPU without AVX2)."""
    env = dict(os.environ if environ is None else environ)
    env[_FP_PINNED] = "1"
    baseline, found = numpy_simd()
    if not {"AVX2", "X86_V3"} & set(baseline + found):
        return env
    wider = [f for f in found if f.startswith("AVX512") or f == "X86_V4"]
    if wider:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(wider)
    env["OPENBLAS_CORETYPE"] = "Haswell"
    return env


def numpy_simd() -> tuple[list[str], list[str]]:
    """numpy's SIMD baseline and the dispatched targets this CPU has (``numpy.show_config``'s
    ``"SIMD Extensions"``: names as ``NPY_DISABLE_CPU_FEATURES`` takes them)."""
    import numpy as np

    simd = (np.show_config(mode="dicts") or {}).get("SIMD Extensions", {})
    return list(simd.get("baseline", [])), list(simd.get("found", []))


def compute_cheap(names: list[str]) -> dict[str, str]:
    """The cheap tables ``names``, computed under :func:`pinned_fp_env` (in a child process,
    since numpy and OpenBLAS read their settings when they load)."""
    if not names:
        return {}
    if os.environ.get(_FP_PINNED) == "1":
        return {name: TABLES[name]() for name in names}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "tables.json"
        code = (
            "import json, sys; from benchmarks.regenerate_docs import compute_cheap; "
            "open(sys.argv[1], 'w').write(json.dumps(compute_cheap(sys.argv[2:])))"
        )
        subprocess.run([sys.executable, "-c", code, str(out), *names],
                       env=pinned_fp_env(module_env()), check=True)  # fmt: skip
        tables: dict[str, str] = json.loads(out.read_text())
    return tables


def parse_args(argv: list[str] | None) -> tuple[argparse.ArgumentParser, argparse.Namespace]:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.regenerate_docs", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--check", action="store_true", help="exit 1 if a table is stale")
    parser.add_argument(
        "--slow", action="store_true", help="re-measure the slow tables (minutes to an hour)"
    )
    parser.add_argument(
        "--only", action="append", choices=sorted([*WHERE, MEDIA]), help="these tables (media)"
    )
    parser.add_argument("--root", type=Path, default=ROOT, help="the repository (default: this)")
    args = parser.parse_args(argv)
    if args.check and args.slow:
        parser.error("--check measures nothing; it cannot be combined with --slow")
    return parser, args


def read_files(parser: argparse.ArgumentParser, root: Path, names: list[str]) -> dict[Path, str]:
    """The text of each file holding a block of ``names``; a parser error (before any
    computing) if a file or a block's markers are missing."""
    files: dict[Path, str] = {}
    for name in names:
        path = root / WHERE[name]
        if not path.is_file():
            parser.error(f"{path} does not exist")
        text = files.setdefault(path, path.read_text())
        try:
            replace_block(text, name, "")
        except ValueError as exc:
            parser.error(f"{path}: {exc}")
    return files


def measure(root: Path, names: list[str]) -> None:
    """``--slow``: run each slow table's ``measure`` once (tables sharing one share it)."""
    measured: list[Callable[[Path], None]] = []
    for name in names:
        if name in SLOW_TABLES and SLOW_TABLES[name].measure not in measured:
            measured.append(SLOW_TABLES[name].measure)
            print(f"measuring {name} ({SLOW_TABLES[name].measure.__name__}) ...", flush=True)
            measured[-1](root)


def slow_block(
    parser: argparse.ArgumentParser, args: argparse.Namespace, name: str, text: str
) -> tuple[str, str | None]:
    """The slow table ``name`` rendered from its results, and with ``--check`` a complaint
    if the block now in ``text`` has no well-formed first line (else None)."""
    current = _block(name).search(text)
    assert current is not None
    first = current.group(2).split("\n", 1)[0]
    bad = None
    if args.check and not (PROVENANCE.match(first) or PENDING.match(first)):
        bad = f"{name} ({WHERE[name]}): {first[:80]!r}"
    try:
        return SLOW_TABLES[name].block(args.root, name), bad
    except (ValueError, KeyError, OSError) as exc:
        parser.error(f"table {name!r}: {exc}")


def render(
    parser: argparse.ArgumentParser,
    args: argparse.Namespace,
    names: list[str],
    files: dict[Path, str],
) -> tuple[list[str], list[str]]:
    """Every table of ``names`` into ``files`` (changed in place): the stale tables and
    the malformed provenance lines."""
    cheap = compute_cheap([name for name in names if name in TABLES])
    stale, malformed = [], []
    for name in names:
        path = args.root / WHERE[name]
        if name in TABLES:
            table = cheap[name]
        elif name in RESULTS_TABLES:
            table = RESULTS_TABLES[name].block(args.root)
        else:
            table, bad = slow_block(parser, args, name, files[path])
            malformed += [bad] if bad else []
        new = replace_block(files[path], name, table)
        if new != files[path]:
            stale.append(f"{name} ({WHERE[name]})")
        files[path] = new
    return stale, malformed


def report_check(
    stale: list[str],
    malformed: list[str],
    count: int,
    media: list[str] | None = None,
    derived: list[str] | None = None,
) -> int:
    """``--check``'s verdict: 1 (and what is wrong, on stderr) or 0. ``media``: what makes
    the media stale (None: not checked); ``derived``: what makes the files of the results
    tables stale (the sweep's report)."""
    if derived:
        print("stale reports: " + "; ".join(derived), file=sys.stderr)
        print(f"regenerate: {REGENERATE}", file=sys.stderr)
    if malformed:
        print("malformed provenance lines: " + "; ".join(malformed), file=sys.stderr)
    if stale:
        print("stale tables: " + ", ".join(stale), file=sys.stderr)
        print(f"regenerate: {REGENERATE}", file=sys.stderr)
    if media:
        print("stale media: " + "; ".join(media), file=sys.stderr)
        print(f"regenerate: {make_media.COMMAND}", file=sys.stderr)
    if stale or malformed or media or derived:
        return 1
    print(f"{count} tables up to date" + ("" if media is None else ", and the media"))
    return 0


def refresh_results(args: argparse.Namespace, names: list[str]) -> list[str]:
    """The results tables' derived files (the sweep's report): with ``--check`` what is
    stale in them (returned); else those stale are rewritten (nothing returned)."""
    found = []
    for name in names:
        if name not in RESULTS_TABLES:
            continue
        what = RESULTS_TABLES[name].stale(args.root)
        if what and not args.check:
            print(f"{name}: {'; '.join(what)}: rewriting ...", flush=True)
            RESULTS_TABLES[name].write(args.root)
        found += [f"{name} ({w})" for w in what]
    return found if args.check else []


def main(argv: list[str] | None = None) -> int:
    parser, args = parse_args(argv)
    chosen = args.only or [*WHERE, MEDIA]
    names = [name for name in chosen if name != MEDIA]
    files = read_files(parser, args.root, names)  # markers first: before any computing
    if args.slow:
        measure(args.root, names)
        # the files may have been edited while measuring: render into the new text
        files = {path: path.read_text() for path in files}
    derived = refresh_results(args, names)
    stale, malformed = render(parser, args, names, files)
    media = make_media.stale(args.root) if MEDIA in chosen else None
    if args.check:
        return report_check(stale, malformed, len(names), media, derived)
    for path, text in files.items():
        write_text(path, text)
    print(
        f"rewrote {len(stale)} of {len(names)} tables" + (": " + ", ".join(stale) if stale else "")
    )
    if media:
        print(f"media stale ({'; '.join(media)}): {make_media.COMMAND} ...", flush=True)
        make_media.make(args.root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
