"""The generated tables of ``docs/expert.md``: the manifold and the gains, the paper's scenario
through the expert, the discretisations and the random starts (cheap and deterministic:
recomputed on every run, checked in CI)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from benchmarks.tables.common import num


def _metrics_cells(m: dict[str, float]) -> str:
    return (
        f"{m['rms_error']:.3e} | {m['max_error']:.3e} | {m['reaching_time']:.3f} | "
        f"{m['max_torque']:.3f}"
    )


def expert_reproduce() -> str:
    """``pendubot reproduce`` for each combination: through ``gym.make`` and ``predict``."""
    import gymnasium as gym

    import pendubot_env  # noqa: F401
    from agents.evaluation.paper import PAPER_EXO_STATE, PAPER_STATE, rollout_env, tracking_metrics
    from agents.policies.classical import make_expert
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
    from agents.evaluation.paper import (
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


def expert_discretisation_computed() -> str:
    """``bench_discretisation.py --manifold computed --no-first-order``: both schemes."""
    from agents.evaluation.paper import (
        PAPER_EXO_STATE,
        PAPER_STATE,
        simulate_closed_loop,
        tracking_metrics,
    )
    from controllers.policy import SuperTwistingExpert

    lines = [
        "| dt (s) | explicit RMS e | implicit RMS e | explicit TV/s | implicit TV/s |",
        "|---|---|---|---|---|",
    ]
    for dt in (0.001, 0.002, 0.005, 0.01, 0.02):
        m = {}
        for disc in ("explicit", "implicit"):
            expert = SuperTwistingExpert(manifold="computed", gains="paper", dt=dt,
                                         discretisation=disc)  # fmt: skip
            tr = simulate_closed_loop(expert, PAPER_STATE, PAPER_EXO_STATE, 30.0)
            m[disc] = tracking_metrics(tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"])
        lines.append(
            f"| {dt:g} | {m['explicit']['rms_error']:.3e} | {m['implicit']['rms_error']:.3e} | "
            f"{m['explicit']['torque_tv_per_s']:.3f} | {m['implicit']['torque_tv_per_s']:.3f} |"
        )
    return "\n".join(lines)


def expert_random_starts() -> str:
    """``bench_random_starts.py``: the env's default starts (seeds 0-199), dt 0.01, 30 s."""
    import gymnasium as gym
    import numpy as np

    import pendubot_env  # noqa: F401
    from agents.evaluation.paper import simulate_closed_loop
    from agents.policies.classical import make_expert

    env = gym.make("PendubotTrack-v0", dt=0.01)
    xs, ws = [], []
    for s in range(200):
        _, info = env.reset(seed=s)
        xs.append(info["state"])
        ws.append(info["exo_state"])
    lines = ["| scheme | admissible runs (of 200) | failed seeds |", "|---|---|---|"]
    for disc in ("explicit", "implicit"):
        tr = simulate_closed_loop(make_expert(env, discretisation=disc), np.array(xs),
                                  np.array(ws), 30.0)  # fmt: skip
        q1, q2 = tr["x"][:, :, 0], tr["x"][:, :, 1]
        ok = np.all(np.abs(q2) < np.pi / 2, axis=0) & np.all(
            np.abs(q1 - np.pi / 2) < np.pi / 2, axis=0
        )
        failed = ", ".join(str(int(i)) for i in np.flatnonzero(~ok))
        lines.append(f"| {disc} | {int(ok.sum())} | {failed} |")
    env.close()
    return "\n".join(lines)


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
        cell = f"{mine:.8g} (pi/2)" if abs(mine - math.pi / 2) < 1e-15 else num(mine, 6)
        lines.append(f"| a{n} | {monomial(i, j)} | {num(paper, 5)} | {cell} |")
    extra = [(k, v) for k, v in order5.items() if sum(k) > 3]
    extra.sort(key=lambda kv: (-kv[0][1], kv[0][0]))
    lines.append(
        "| order 5 only | "
        + ", ".join(monomial(*k) for k, _ in extra)
        + " | — | "
        + ", ".join(num(v, 6) for _, v in extra)
        + " |"
    )
    return "\n".join(lines)


def expert_gains() -> str:
    """The sliding-surface gains: the paper's and those placed at (-5, -5, -5), with the
    eigenvalues of eq. (42) on the printed parameters."""
    import numpy as np

    from controllers.gains import PAPER_GAINS, compute_gains, sliding_closed_loop_matrix

    def eigenvalues(gains: object) -> tuple[str, Any]:
        ev = np.linalg.eigvals(sliding_closed_loop_matrix(gains))  # type: ignore[arg-type]
        ev = ev[np.lexsort((ev.imag, -ev.real))]
        cells = []
        for z in ev:
            if abs(z.imag) < 1e-3:
                cells.append(num(float(z.real), 4))
            elif z.imag > 0:
                cells.append(f"{num(float(z.real), 4)} +- {num(float(z.imag), 4)}j")
        return ", ".join(cells), np.real(np.poly(ev))

    lines = [
        "| | k1 | k2 | k3 | eigenvalues of eq. (42) on the paper's printed parameters |",
        "|---|---|---|---|---|",
    ]
    placed = compute_gains((-5.0, -5.0, -5.0))
    for name, g in (("paper (Sec. V)", PAPER_GAINS), ("computed, poles (-5, -5, -5)", placed)):
        ev, poly = eigenvalues(g)
        if g is placed:
            ev += " (char. poly " + ", ".join(num(float(c), 4) for c in poly) + ")"
        lines.append(f"| {name} | {num(g.k1, 5)} | {num(g.k2, 5)} | {num(g.k3, 5)} | {ev} |")
    return "\n".join(lines)


#: name -> the function returning the table
TABLES: dict[str, Callable[[], str]] = {
    "expert-manifold": expert_manifold,
    "expert-gains": expert_gains,
    "expert-reproduce": expert_reproduce,
    "expert-discretisation": expert_discretisation,
    "expert-discretisation-computed": expert_discretisation_computed,
    "expert-random-starts": expert_random_starts,
}
