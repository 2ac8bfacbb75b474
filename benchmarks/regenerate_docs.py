"""Regenerate the measured tables of the docs from the code, so that they cannot drift.

A generated table stands between two markers in a Markdown file::

    <!-- BEGIN GENERATED expert-reproduce: python benchmarks/regenerate_docs.py -->
    | ... the table ... |
    <!-- END GENERATED expert-reproduce -->

This script recomputes every table it knows (:data:`TABLES`) and rewrites what stands
between its markers; the prose around them is left alone. The tables here are cheap and
deterministic (the paper's scenario through the expert, seconds each), so ``--check`` can run
in CI: it recomputes them and exits 1, naming the stale tables, when a file differs.

    python benchmarks/regenerate_docs.py                 # rewrite the tables
    python benchmarks/regenerate_docs.py --check         # exit 1 if one is stale
    python benchmarks/regenerate_docs.py --only expert-discretisation --root DIR

Not generated yet (still measured by hand, with their command, date and commit next to them):
the speed tables (``docs/performance.md``, a quiet machine), the RL and robustness tables
(minutes to hours), the manifold-coefficient and gain tables of ``docs/expert.md``.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _metrics_cells(m: dict[str, float]) -> str:
    return (
        f"{m['rms_error']:.3e} | {m['max_error']:.3e} | {m['reaching_time']:.3f} | "
        f"{m['max_torque']:.3f}"
    )


def expert_reproduce() -> str:
    """``pendubot reproduce`` for each combination: through ``gym.make`` and ``predict``."""
    import gymnasium as gym

    import pendubot_env  # noqa: F401
    from agents.expert import (
        PAPER_EXO_STATE,
        PAPER_STATE,
        make_expert,
        rollout_env,
        tracking_metrics,
    )
    from pendubot_env.params import ExosystemParams

    combos = [
        (dt, manifold, gains, "explicit")
        for dt in (0.001, 0.01)
        for manifold in ("paper", "constraint", "computed")
        for gains in ("paper", "computed")
    ]
    combos += [(0.01, "paper", "paper", "implicit"), (0.01, "computed", "paper", "implicit")]
    lines = [
        "| dt (s) | manifold | gains | discretisation | RMS e (rad) | max e (rad) | reaching (s) "
        "| max abs tau (N m) | q1 min / max (deg) | torque TV/s (N m/s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for dt, manifold, gains, disc in combos:
        env = gym.make("PendubotTrack-v0", dt=dt, exo=ExosystemParams(alpha=0.3, amplitude=1.0))
        expert = make_expert(env, manifold=manifold, gains=gains, discretisation=disc)
        tr = rollout_env(env, expert, state=PAPER_STATE, exo_state=PAPER_EXO_STATE)
        env.close()
        m = tracking_metrics(tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"])
        lines.append(
            f"| {dt:g} | {manifold} | {gains} | {disc} | {_metrics_cells(m)} | "
            f"{m['q1_min_deg']:.1f} / {m['q1_max_deg']:.1f} | {m['torque_tv_per_s']:.2f} |"
        )
    return "\n".join(lines)


def expert_discretisation() -> str:
    """``benchmarks/bench_discretisation.py``'s table: the paper's manifold and gains."""
    from agents.expert import (
        PAPER_EXO_STATE,
        PAPER_STATE,
        simulate_closed_loop,
        tracking_metrics,
    )
    from controllers.policy import SuperTwistingExpert

    lines = [
        "| dt (s) | law | discret. | RMS e (rad) | max e (rad) | reach (s) | max abs tau (N m) "
        "| TV/s (N m/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    variants = (
        ("super-twisting", "explicit", "super_twisting"),
        ("super-twisting", "implicit", "super_twisting"),
        ("first order (K = -3)", "-", "first_order"),
    )
    for dt in (0.001, 0.002, 0.005, 0.01, 0.02):
        for name, disc, law in variants:
            expert = SuperTwistingExpert(
                manifold="paper", gains="paper", dt=dt,
                discretisation="explicit" if disc == "-" else disc, law=law,
            )  # fmt: skip
            tr = simulate_closed_loop(expert, PAPER_STATE, PAPER_EXO_STATE, 30.0)
            m = tracking_metrics(tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"])
            lines.append(
                f"| {dt:g} | {name} | {disc} | {_metrics_cells(m)} | {m['torque_tv_per_s']:.3f} |"
            )
    return "\n".join(lines)


#: name -> (file relative to the repository, function returning the table)
TABLES: dict[str, tuple[str, Callable[[], str]]] = {
    "expert-reproduce": ("docs/expert.md", expert_reproduce),
    "expert-discretisation": ("docs/expert.md", expert_discretisation),
}


def _block(name: str) -> re.Pattern[str]:
    return re.compile(
        rf"(<!-- BEGIN GENERATED {re.escape(name)}:[^\n]*-->\n)(.*?)(<!-- END GENERATED "
        rf"{re.escape(name)} -->)",
        re.DOTALL,
    )


def replace_block(text: str, name: str, table: str) -> str:
    """``text`` with the block ``name`` holding ``table``; ``ValueError`` if the markers are
    missing or appear more than once."""
    pattern = _block(name)
    found = pattern.findall(text)
    if len(found) != 1:
        raise ValueError(f"table {name!r}: expected one pair of markers, found {len(found)}")
    return pattern.sub(lambda m: m.group(1) + table + "\n" + m.group(3), text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a table is stale")
    parser.add_argument("--only", action="append", choices=sorted(TABLES), help="these tables")
    parser.add_argument("--root", type=Path, default=ROOT, help="the repository (default: this)")
    args = parser.parse_args(argv)
    names = args.only or list(TABLES)
    files: dict[Path, str] = {}
    for name in names:  # markers first: a missing one is an error before any computing
        path = args.root / TABLES[name][0]
        if not path.is_file():
            parser.error(f"{path} does not exist")
        text = files.setdefault(path, path.read_text())
        try:
            replace_block(text, name, "")
        except ValueError as exc:
            parser.error(f"{path}: {exc}")
    stale = []
    for name in names:
        path = args.root / TABLES[name][0]
        new = replace_block(files[path], name, TABLES[name][1]())
        if new != files[path]:
            stale.append(f"{name} ({TABLES[name][0]})")
        files[path] = new
    if args.check:
        if stale:
            print("stale tables: " + ", ".join(stale), file=sys.stderr)
            print("regenerate: python benchmarks/regenerate_docs.py", file=sys.stderr)
            return 1
        print(f"{len(names)} tables up to date")
        return 0
    for path, text in files.items():
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    print(
        f"rewrote {len(stale)} of {len(names)} tables" + (": " + ", ".join(stale) if stale else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
