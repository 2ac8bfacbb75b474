"""What a policy's tracking error is made of: its offset, its slow part and its fast part, and
the torque's total variation, on the paper's start over the steady state [10, 30] s of one
30-s episode (the window of :mod:`benchmarks.reward_ranking`).

An error that is mostly an offset is what an integral action removes; one at the
reference's frequency (alpha / 2 pi = 0.048 Hz) is a wrong feedforward; one above a few Hz
comes with a chattering torque. The columns tell which (docs/rl.md, "Precision")::

    python -m benchmarks.error_anatomy [--policies expert,shipped:ppo] [--json FILE]

The shares are of the error's power over the window, ``mean(e^2)``: the offset's is
``mean(e)^2 / mean(e^2)``; the low-frequency share is the periodogram's power below 0.2 Hz,
the offset included, over the total; the high-frequency share is the power above 5 Hz.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks.reward_ranking import WINDOW, paper_trajectory, policies_main

#: the bands of the error's power, Hz
LOW_HZ, HIGH_HZ = 0.2, 5.0


def anatomy(policy_name: str) -> dict[str, Any]:
    """The error's mean, standard deviation, RMS and power shares, and the torque's total
    variation per second, over :data:`WINDOW` of one episode from the paper's start."""
    from agents.evaluation.metrics import total_variation_per_second

    traj = paper_trajectory(policy_name)
    t = traj.time[:-1]  # the torque of step k is held over [t_k, t_k+1)
    inside = (t >= WINDOW[0]) & (t < WINDOW[1] - 1e-9)
    row: dict[str, Any] = {"policy": policy_name, "terminated": bool(traj.terminated)}
    if traj.terminated or inside.sum() < 4:
        return row
    e = traj.state[:-1, 1][inside] - traj.exo_state[:-1, 1][inside]
    power = np.abs(np.fft.rfft(e)) ** 2
    freqs = np.fft.rfftfreq(e.size, d=traj.dt)
    return {
        **row,
        "mean_error": float(np.mean(e)),
        "error_std": float(np.std(e)),
        "rms_error": float(np.sqrt(np.mean(e**2))),
        "offset_share": float(np.mean(e) ** 2 / np.mean(e**2)),
        "low_share": float(power[freqs < LOW_HZ].sum() / power.sum()),
        "high_share": float(power[freqs > HIGH_HZ].sum() / power.sum()),
        "torque_tv_per_s": float(total_variation_per_second(traj.torque[inside], traj.dt)),
    }


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| policy | mean error, rad | error std, rad | RMS, rad | offset share | below "
        f"{LOW_HZ} Hz | above {HIGH_HZ:g} Hz | torque TV, N m/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "rms_error" not in r:
            lines.append(f"| {r['policy']} | falls | - | - | - | - | - | - |")
            continue
        lines.append(
            f"| {r['policy']} | {r['mean_error']:+.2e} | {r['error_std']:.2e} | "
            f"{r['rms_error']:.2e} | {r['offset_share']:.2f} | {r['low_share']:.2f} | "
            f"{r['high_share']:.3f} | {r['torque_tv_per_s']:.3g} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    return policies_main(argv, "benchmarks.error_anatomy", __doc__, anatomy, table)


if __name__ == "__main__":
    raise SystemExit(main())
