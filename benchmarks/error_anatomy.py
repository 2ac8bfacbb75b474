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

import argparse
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pendubot_env
from benchmarks.provenance import provenance, write_results
from benchmarks.reward_ranking import PAPER_OPTIONS, WINDOW

#: the bands of the error's power, Hz
LOW_HZ, HIGH_HZ = 0.2, 5.0


def anatomy(policy_name: str) -> dict[str, Any]:
    """The error's mean, standard deviation, RMS and power shares, and the torque's total
    variation per second, over :data:`WINDOW` of one episode from the paper's start."""
    from agents import make_policy
    from agents.evaluation.metrics import total_variation_per_second
    from agents.evaluation.rollout import rollout

    env = gym.make(pendubot_env.ENV_ID_V2)
    traj = rollout(env, make_policy(policy_name), seed=0, options=dict(PAPER_OPTIONS))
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
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", default="expert,shipped:ppo")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.policies.split(",") if n.strip()]
    if not names:
        parser.error("--policies: at least one policy")
    prov = provenance("python -m benchmarks.error_anatomy " + " ".join(sys.argv[1:]))
    rows = [anatomy(n) for n in names]
    print(table(rows))
    if args.json is not None:
        write_results(args.json, {"provenance": prov, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
