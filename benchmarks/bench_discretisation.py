"""Tracking accuracy of the super-twisting expert against the control period, both discretisations.

For each ``dt`` in (0.001, 0.002, 0.005, 0.01, 0.02) and each discretisation (explicit,
implicit), plus the first-order law ``tau = -K sign(sigma)`` for reference, runs the paper's
scenario (x0 = (1.3, 0.2, 0, 0), w0 = (0, 1), alpha 0.3, 30 s) on the nominal plant with
:func:`agents.evaluation.paper.simulate_closed_loop` (the env's RK4 integration and exact exosystem,
without the gym wrapper) and prints: RMS and max of q2 - w2 over [10, 30] s, reaching time,
max |torque| and the torque's total variation per second over [10, 30] s.

    python -m benchmarks.bench_discretisation [--manifold paper] [--gains paper] [--no-first-order]
"""

from __future__ import annotations

import argparse
import time

from agents.evaluation.paper import (
    PAPER_EXO_STATE,
    PAPER_STATE,
    simulate_closed_loop,
    tracking_metrics,
)
from controllers.policy import SuperTwistingExpert

DTS = (0.001, 0.002, 0.005, 0.01, 0.02)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--manifold", default="paper", choices=("paper", "constraint", "computed"))
    parser.add_argument("--gains", default="paper", choices=("paper", "computed"))
    parser.add_argument("--no-first-order", action="store_true", help="skip the first-order law")
    args = parser.parse_args()
    variants = [("explicit", "super_twisting"), ("implicit", "super_twisting")]
    if not args.no_first_order:
        variants.append(("-", "first_order"))
    print(f"manifold={args.manifold} gains={args.gains}, paper's scenario, 30 s, nominal plant")
    header = (
        f"{'dt (s)':>7} {'law':>15} {'discret.':>9} {'RMS e (rad)':>12} {'max e (rad)':>12} "
        f"{'reach (s)':>9} {'max|tau|':>9} {'TV/s (Nm/s)':>12} {'wall (s)':>8}"
    )
    print(header)
    print("-" * len(header))
    for dt in DTS:
        for disc, law in variants:
            expert = SuperTwistingExpert(
                manifold=args.manifold,
                gains=args.gains,
                dt=dt,
                discretisation=disc if disc != "-" else "explicit",
                law=law,
            )
            t0 = time.perf_counter()
            tr = simulate_closed_loop(expert, PAPER_STATE, PAPER_EXO_STATE, 30.0)
            wall = time.perf_counter() - t0
            m = tracking_metrics(tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"])
            print(
                f"{dt:>7g} {law:>15} {disc:>9} {m['rms_error']:>12.3e} {m['max_error']:>12.3e} "
                f"{m['reaching_time']:>9.3f} {m['max_torque']:>9.3f} "
                f"{m['torque_tv_per_s']:>12.3f} {wall:>8.1f}"
            )


if __name__ == "__main__":
    main()
