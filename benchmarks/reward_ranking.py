"""Does ``PendubotTrack-v2``'s reward rank the precise policy first? The mean reward per step
and the RMS tracking error of the expert and of shipped agents on the paper's start, over the
steady state [10, 30] s of one 30-s episode.

A reward that paid an imprecise policy more than the expert would explain an RL agent's
error by the task's design, not by the learner; this is the check made before tuning the
learner (docs/rl.md, "Precision")::

    python -m benchmarks.reward_ranking [--policies expert,shipped:ppo] [--json FILE]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

import pendubot_env
from benchmarks.provenance import provenance, write_results

if TYPE_CHECKING:
    from agents.evaluation.rollout import Trajectory

#: the paper's initial state and exosystem state (suite v1's ``nominal/paper``)
PAPER_OPTIONS = {"state": (1.3, 0.2, 0.0, 0.0), "exo_state": (0.0, 1.0)}
#: the steady-state window, s
WINDOW = (10.0, 30.0)


def paper_trajectory(policy_name: str) -> Trajectory:
    """One 30-s episode of the policy called ``policy_name`` on ``PendubotTrack-v2`` from the
    paper's start (:data:`PAPER_OPTIONS`, env seed 0)."""
    from agents import make_policy
    from agents.evaluation.rollout import rollout

    env = gym.make(pendubot_env.ENV_ID_V2)
    return rollout(env, make_policy(policy_name), seed=0, options=dict(PAPER_OPTIONS))


def score(policy_name: str) -> dict[str, Any]:
    """Mean reward per step and RMS of ``q2 - w2`` over :data:`WINDOW` of one episode."""
    traj = paper_trajectory(policy_name)
    t = traj.time[1:]  # the reward of step k is earned over (t_k, t_k+1]
    inside = (t > WINDOW[0]) & (t <= WINDOW[1] + 1e-9)
    error = traj.state[1:, 1] - traj.exo_state[1:, 1]
    return {
        "policy": policy_name,
        "steps": int(inside.sum()),
        "terminated": bool(traj.terminated),
        "mean_reward": float(np.mean(traj.reward[inside])),
        "rms_error": float(np.sqrt(np.mean(error[inside] ** 2))),
    }


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| policy | steps in [10, 30] s | fell | mean reward per step | RMS error, rad |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['policy']} | {r['steps']} | {'yes' if r['terminated'] else 'no'} | "
            f"{r['mean_reward']:.4f} | {r['rms_error']:.3g} |"
        )
    return "\n".join(lines)


def policies_main(
    argv: list[str] | None,
    module: str,
    doc: str,
    row: Callable[[str], dict[str, Any]],
    render: Callable[[list[dict[str, Any]]], str],
) -> int:
    """The command line of a benchmark that scores ``--policies`` one row each: print
    ``render`` of the rows, and with ``--json FILE`` write them with the provenance of
    ``python -m module ...``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--policies", default="expert,shipped:ppo")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.policies.split(",") if n.strip()]
    if not names:
        parser.error("--policies: at least one policy")
    prov = provenance(f"python -m {module} " + " ".join(sys.argv[1:]))
    rows = [row(n) for n in names]
    print(render(rows))
    if args.json is not None:
        write_results(args.json, {"provenance": prov, "rows": rows})
    return 0


def main(argv: list[str] | None = None) -> int:
    return policies_main(argv, "benchmarks.reward_ranking", __doc__, score, table)


if __name__ == "__main__":
    raise SystemExit(main())
