"""How many of PendubotTrack-v0's default random starts the expert keeps admissible, per scheme.

Draws the initial plant and exosystem states of ``reset(seed=s)`` for s = 0 .. N-1 (the env's
default starting distribution), runs the expert at the env's dt for 30 s on the nominal plant
with the batched env-free loop, and counts the runs that stay in |q2| < pi/2, |q1 - pi/2| < pi/2.

    python -m benchmarks.bench_random_starts [--n 200] [--dt 0.01]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import pendubot_env  # noqa: F401  (registers PendubotTrack-v0)
from agents.evaluation.paper import simulate_closed_loop
from agents.policies.classical import make_expert


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200)
    parser.add_argument("--dt", type=float, default=0.01)
    args = parser.parse_args()
    env = gym.make("PendubotTrack-v0", dt=args.dt)
    xs, ws = [], []
    for s in range(args.n):
        _, info = env.reset(seed=s)
        xs.append(info["state"])
        ws.append(info["exo_state"])
    x0, w0 = np.array(xs), np.array(ws)
    for disc in ("explicit", "implicit"):
        tr = simulate_closed_loop(make_expert(env, discretisation=disc), x0, w0, 30.0)
        q1, q2 = tr["x"][:, :, 0], tr["x"][:, :, 1]
        ok = np.all(np.abs(q2) < np.pi / 2, axis=0) & np.all(
            np.abs(q1 - np.pi / 2) < np.pi / 2, axis=0
        )
        print(
            f"dt={args.dt:g} {disc:>8}: {ok.sum()}/{ok.size} admissible; failed seeds "
            f"{np.nonzero(~ok)[0].tolist()}"
        )


if __name__ == "__main__":
    main()
