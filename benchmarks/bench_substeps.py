"""Accuracy of the RK4 substep choices at dt = 0.001 (``batched_closed_loop(substeps=None)``).

Prints one table: the error of one control period and of a 0.3 s open-loop run with 1 and 4
substeps against 32 substeps, and the expert's closed loop (81 starts, 2 s) with 1 and 4
substeps against 16. Run: ``taskset -c 1 python -m benchmarks.bench_substeps`` (~20 s).
Deterministic (seeded): ``python -m benchmarks.regenerate_docs`` renders :func:`markdown` into
``docs/performance.md`` (table ``performance-substeps``) and ``--check`` checks it in CI.
"""

from __future__ import annotations

import numpy as np

from agents.evaluation.batch_rollout import batched_closed_loop
from controllers.policy import SuperTwistingExpert
from pendubot_env import PendubotParams
from pendubot_env.integrators import rk4_step

DT = 0.001


def comparisons() -> list[tuple[str, str]]:
    """(comparison, max error) rows; the errors to two significant digits."""
    p = PendubotParams()
    rng = np.random.default_rng(0)
    rows: list[tuple[str, str]] = []
    x = np.c_[np.pi / 2 + rng.uniform(-0.5, 0.5, (2000, 2)), rng.uniform(-5, 5, (2000, 2))]
    tau = rng.uniform(-4, 4, 2000)
    ref = rk4_step(x, tau, DT, p, substeps=32)
    for n in (1, 4):
        d = np.abs(rk4_step(x, tau, DT, p, substeps=n) - ref)
        rows.append((f"one period, 2000 random states (abs(q - pi/2) <= 0.5, abs(dq) <= 5), "
                     f"substeps={n} vs 32",
                     f"{d[:, :2].max():.1e} rad, {d[:, 2:].max():.1e} rad/s"))  # fmt: skip
    x1 = np.array([np.pi / 2, 0, 0, 0]) + rng.uniform(-0.05, 0.05, (200, 4))
    xr = x1.copy()
    worst = 0.0
    for k in range(300):
        t = np.full(200, 0.3 * np.sin(3 * k * DT))
        x1 = rk4_step(x1, t, DT, p, substeps=1)
        xr = rk4_step(xr, t, DT, p, substeps=32)
        worst = max(worst, float(np.abs(x1[:, :2] - xr[:, :2]).max()))
    rows.append(("open loop 0.3 s, 200 starts near upright, substeps=1 vs 32", f"{worst:.1e} rad"))
    g = np.linspace(-0.3, 0.3, 9)
    q1, q2 = np.meshgrid(0.5 * np.pi + g, g, indexing="ij")
    x0 = np.c_[q1.ravel(), q2.ravel(), np.zeros((81, 2))]
    w0 = np.tile([0.0, 1.0], (81, 1))
    expert = SuperTwistingExpert(dt=DT)
    ref_cl = batched_closed_loop(expert, x0, w0, duration=2.0, dt=DT, substeps=16)
    assert ref_cl.state is not None
    for n in (1, 4):
        r = batched_closed_loop(expert, x0, w0, duration=2.0, dt=DT, substeps=n)
        assert r.state is not None
        live = ~ref_cl.terminated & ~r.terminated
        d = np.abs(r.state[live, :, :2] - ref_cl.state[live, :, :2]).max()
        same = bool(np.array_equal(r.terminated, ref_cl.terminated))
        falls = "the same rows fall" if same else "DIFFERENT rows fall"
        rows.append(
            (f"expert closed loop 2 s, 81 starts, substeps={n} vs 16", f"{d:.1e} rad, {falls}")
        )
    return rows


def markdown(rows: list[tuple[str, str]]) -> str:
    """The rows as a Markdown table."""
    lines = ["| comparison (dt = 0.001) | max error |", "|---|---|"]
    return "\n".join(lines + [f"| {name} | {val} |" for name, val in rows])


def main() -> None:
    print(markdown(comparisons()))


if __name__ == "__main__":
    main()
