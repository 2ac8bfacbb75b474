"""Policies, evaluation, RL training and the ``pendubot`` command line.

The public API is re-exported here, and loaded lazily: ``import agents`` imports nothing
heavy (no torch, no SB3, no numba kernels); a name is imported from its wing on first use.

>>> from agents import make_expert, rollout, compute_metrics  # doctest: +SKIP

The wings (``docs/architecture.md`` says what each may import):

* :mod:`agents.policies`: everything with SB3's ``predict``: the expert and baselines by
  name, SB3 model files and the shipped agents, the residual agent, observation histories;
* :mod:`agents.evaluation`: rollouts, the batched closed loop, metrics, the benchmark suite,
  ``compare``, robustness, region of attraction and the paper's scenario;
* :mod:`agents.rl`: training, tuning, imitation, the SB3 ``VecEnv`` adapters, learning curves;
* :mod:`agents.cli`: the ``pendubot`` command line, one thin module per command.

Run directories, atomic writes and manifests (:mod:`agents.outputs`), the algorithm registry
(:mod:`agents.algos`) and the RL Zoo's file formats (:mod:`agents.zoo`) sit at the top, where
every wing reaches them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: public name -> the module that defines it
_EXPORTS: dict[str, str] = {
    # policies
    "Policy": "agents.policies.base",
    "make_expert": "agents.policies.classical",
    "make_policy": "agents.policies.registry",
    "available_policies": "agents.policies.registry",
    "load_agent": "agents.policies.sb3_models",
    "save_agent": "agents.policies.sb3_models",
    "shipped_agents": "agents.policies.sb3_models",
    "POLICY_NAMES": "agents.policies.registry",
    "describe_policy": "agents.policies.registry",
    "policy_label": "agents.policies.registry",
    # evaluation
    "PAPER_STATE": "agents.evaluation.paper",
    "PAPER_EXO_STATE": "agents.evaluation.paper",
    "rollout_env": "agents.evaluation.paper",
    "simulate_closed_loop": "agents.evaluation.paper",
    "tracking_metrics": "agents.evaluation.paper",
    "Trajectory": "agents.evaluation.rollout",
    "rollout": "agents.evaluation.rollout",
    "batched_closed_loop": "agents.evaluation.batch_rollout",
    "MetricsConfig": "agents.evaluation.metrics",
    "compute_metrics": "agents.evaluation.metrics",
    "Suite": "agents.evaluation.suite",
    "default_suite": "agents.evaluation.suite",
    "quick_suite": "agents.evaluation.suite",
    "run_suite": "agents.evaluation.evaluate",
    "evaluate_episodes": "agents.evaluation.evaluate",
    "summarize_results": "agents.evaluation.evaluate",
    "format_table": "agents.evaluation.evaluate",
    "compare": "agents.evaluation.compare",
    "region_of_attraction": "agents.evaluation.roa",
    "SweepConfig": "agents.evaluation.robustness",
    "run_sweep": "agents.evaluation.robustness",
    # rl
    "shipped_curves": "agents.rl.learning_curves",
    "TrainOptions": "agents.rl.config",
    "train": "agents.rl.train",
}

__all__ = [
    "PAPER_EXO_STATE",
    "PAPER_STATE",
    "POLICY_NAMES",
    "MetricsConfig",
    "Policy",
    "Suite",
    "SweepConfig",
    "TrainOptions",
    "Trajectory",
    "available_policies",
    "batched_closed_loop",
    "compare",
    "compute_metrics",
    "default_suite",
    "describe_policy",
    "evaluate_episodes",
    "format_table",
    "load_agent",
    "make_expert",
    "make_policy",
    "policy_label",
    "quick_suite",
    "region_of_attraction",
    "rollout",
    "rollout_env",
    "run_suite",
    "run_sweep",
    "save_agent",
    "shipped_agents",
    "shipped_curves",
    "simulate_closed_loop",
    "summarize_results",
    "tracking_metrics",
    "train",
]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from agents.evaluation.batch_rollout import batched_closed_loop
    from agents.evaluation.compare import compare
    from agents.evaluation.evaluate import (
        evaluate_episodes,
        format_table,
        run_suite,
        summarize_results,
    )
    from agents.evaluation.metrics import MetricsConfig, compute_metrics
    from agents.evaluation.paper import (
        PAPER_EXO_STATE,
        PAPER_STATE,
        rollout_env,
        simulate_closed_loop,
        tracking_metrics,
    )
    from agents.evaluation.roa import region_of_attraction
    from agents.evaluation.robustness import SweepConfig, run_sweep
    from agents.evaluation.rollout import Trajectory, rollout
    from agents.evaluation.suite import Suite, default_suite, quick_suite
    from agents.policies.base import Policy
    from agents.policies.classical import make_expert
    from agents.policies.registry import (
        POLICY_NAMES,
        available_policies,
        describe_policy,
        make_policy,
        policy_label,
    )
    from agents.policies.sb3_models import load_agent, save_agent, shipped_agents
    from agents.rl.config import TrainOptions
    from agents.rl.learning_curves import shipped_curves
    from agents.rl.train import train


def __getattr__(name: str) -> Any:
    """Import a public name from its wing on first use (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'agents' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
