"""Pendubot output-tracking environment and its model.

``import pendubot_env`` registers ``PendubotTrack-v0``, ``-v1`` and ``-v2`` with Gymnasium, so
that ``gymnasium.make("PendubotTrack-v2")`` works after it. The ids have the same entry
points; v1 and v2 pass their rewards (:data:`pendubot_env.config.V1_REWARD`,
:data:`~pendubot_env.config.V2_REWARD`) as registration kwargs (``ENV_KWARGS``), which a
keyword argument of ``gym.make`` overrides. The package does
not import Gymnasium itself: the pure model (:mod:`pendubot_env.model`,
:mod:`pendubot_env.params`, ...) serves the controllers without it. If Gymnasium is imported
already, the ids are registered at once; otherwise right after Gymnasium's own import (a
one-shot import hook).

The env classes are imported on first use: ``pendubot_env.PendubotTrackEnv``.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import Any

from pendubot_env.config import V1_REWARD, V2_REWARD
from pendubot_env.params import ExosystemParams, PendubotParams

__all__ = [
    "ENV_ID",
    "ENV_ID_V1",
    "ENV_ID_V2",
    "ENV_KWARGS",
    "ExosystemParams",
    "PendubotParams",
    "PendubotTrackEnv",
    "register_envs",
]
__version__ = "0.2.0"

#: The registered id of the tracking task's first version (kept for the record of its
#: reward's flaw: a tracking fall pays more than a balance; see the Version History).
ENV_ID = "PendubotTrack-v0"
#: The registered id of the tracking task with the reward that encodes the task.
ENV_ID_V1 = "PendubotTrack-v1"
#: The registered id whose tracking reward is gated by the posture (the discounted return
#: ranks a tracking fall below a balance, too).
ENV_ID_V2 = "PendubotTrack-v2"
#: The registration kwargs of each id: the env's keyword arguments that differ from its
#: defaults (which are v0's).
ENV_KWARGS: dict[str, dict[str, float | bool]] = {
    ENV_ID: {},
    ENV_ID_V1: dict(V1_REWARD),
    ENV_ID_V2: dict(V2_REWARD),
}


def register_envs() -> None:
    """Register ``PendubotTrack-v0``, ``-v1`` and ``-v2`` with Gymnasium (imports it;
    idempotent)."""
    import gymnasium as gym

    for env_id, kwargs in ENV_KWARGS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="pendubot_env.env:PendubotTrackEnv",
                vector_entry_point="pendubot_env.vector:PendubotTrackVectorEnv",
                # Truncation after 30 s of simulated time is done by the env itself, for any dt.
                max_episode_steps=None,
                kwargs=dict(kwargs),
            )


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds nothing itself: wraps the loader of ``gymnasium`` to register our ids after it."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        exec_module = loader.exec_module

        def exec_then_register(module: ModuleType) -> None:
            exec_module(module)
            register_envs()

        loader.exec_module = exec_then_register  # type: ignore[method-assign]
        return spec


if "gymnasium" in sys.modules:
    register_envs()
elif not any(isinstance(f, _RegisterAfterGymnasium) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterAfterGymnasium())


def __getattr__(name: str) -> Any:
    if name == "PendubotTrackEnv":
        from pendubot_env.env import PendubotTrackEnv

        return PendubotTrackEnv
    raise AttributeError(f"module 'pendubot_env' has no attribute {name!r}")
