"""Regenerate the measured tables of the docs from the code, so that they cannot drift.

A generated table stands between two markers in a Markdown file::

    <!-- BEGIN GENERATED expert-reproduce: python benchmarks/regenerate_docs.py -->
    | ... the table ... |
    <!-- END GENERATED expert-reproduce -->

This script recomputes every table it knows (:data:`TABLES`) and rewrites what stands
between its markers; the prose around them is left alone. The tables here are cheap and
deterministic (the manifold and gains, and the paper's scenario through the expert, seconds
each), so ``--check`` can run
in CI: it recomputes them and exits 1, naming the stale tables, when a file differs.

    python benchmarks/regenerate_docs.py                 # rewrite the tables
    python benchmarks/regenerate_docs.py --check         # exit 1 if one is stale
    python benchmarks/regenerate_docs.py --only expert-discretisation --root DIR

Not generated yet (still measured by hand, with their command, date and commit next to them):
the speed tables (``docs/performance.md``, a quiet machine), the RL and robustness tables
(minutes to hours).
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


def _num(v: float, sig: int) -> str:
    """``v`` to ``sig`` significant digits, small numbers as ``-2.5675e-4``, zero as ``0``."""
    if v == 0.0:
        return "0"
    if abs(v) < 1e-2:
        mant, exp = f"{v:.{sig - 1}e}".split("e")
        return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"
    return f"{v:.{sig}g}"


def expert_manifold() -> str:
    """The zero-output manifold's coefficients: the paper's (Sec. V) and the computed ones."""
    import math

    from controllers.manifold import PAPER_COEFFICIENTS, PAPER_MONOMIALS, computed_manifold

    def monomial(i: int, j: int) -> str:
        parts = [f"w{k}" + (f"^{p}" if p > 1 else "") for k, p in ((1, i), (2, j)) if p]
        return " ".join(parts) or "1"

    order3 = computed_manifold(order=3).paper_order_coefficients()
    order5 = computed_manifold(order=5).coefficients()
    lines = [
        "| coefficient | monomial | paper (Sec. V) | computed, order 3 and 5 (alpha 0.3, "
        "paper's params) |",
        "|---|---|---|---|",
    ]
    for n, ((i, j), paper, mine) in enumerate(
        zip(PAPER_MONOMIALS, PAPER_COEFFICIENTS, order3, strict=True)
    ):
        cell = f"{mine:.8g} (pi/2)" if abs(mine - math.pi / 2) < 1e-15 else _num(mine, 6)
        lines.append(f"| a{n} | {monomial(i, j)} | {_num(paper, 5)} | {cell} |")
    extra = [(k, v) for k, v in order5.items() if sum(k) > 3]
    extra.sort(key=lambda kv: (-kv[0][1], kv[0][0]))
    lines.append(
        "| order 5 only | "
        + ", ".join(monomial(*k) for k, _ in extra)
        + " | — | "
        + ", ".join(_num(v, 6) for _, v in extra)
        + " |"
    )
    return "\n".join(lines)


def expert_gains() -> str:
    """The sliding-surface gains: the paper's and those placed at (-5, -5, -5), with the
    eigenvalues of eq. (42) on the printed parameters."""
    import numpy as np

    from controllers.gains import PAPER_GAINS, compute_gains, sliding_closed_loop_matrix

    def eigenvalues(gains: object) -> tuple[str, object]:
        ev = np.linalg.eigvals(sliding_closed_loop_matrix(gains))  # type: ignore[arg-type]
        ev = ev[np.lexsort((ev.imag, -ev.real))]
        cells = []
        for z in ev:
            if abs(z.imag) < 1e-3:
                cells.append(_num(float(z.real), 4))
            elif z.imag > 0:
                cells.append(f"{_num(float(z.real), 4)} +- {_num(float(z.imag), 4)}j")
        return ", ".join(cells), np.real(np.poly(ev))

    lines = [
        "| | k1 | k2 | k3 | eigenvalues of eq. (42) on the paper's printed parameters |",
        "|---|---|---|---|---|",
    ]
    placed = compute_gains((-5.0, -5.0, -5.0))
    for name, g in (("paper (Sec. V)", PAPER_GAINS), ("computed, poles (-5, -5, -5)", placed)):
        ev, poly = eigenvalues(g)
        if g is placed:
            ev += " (char. poly " + ", ".join(_num(float(c), 4) for c in poly) + ")"
        lines.append(f"| {name} | {_num(g.k1, 5)} | {_num(g.k2, 5)} | {_num(g.k3, 5)} | {ev} |")
    return "\n".join(lines)


#: name -> (file relative to the repository, function returning the table)
TABLES: dict[str, tuple[str, Callable[[], str]]] = {
    "expert-manifold": ("docs/expert.md", expert_manifold),
    "expert-gains": ("docs/expert.md", expert_gains),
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
