"""The policy protocol every policy of the package follows: SB3's ``predict``.

A policy is anything with ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)``: an SB3 model, the super-twisting expert, a baseline
controller, the residual agent.
"""

from __future__ import annotations

from typing import Any, Protocol

__all__ = ["Policy"]


class Policy(Protocol):
    """SB3's ``PolicyPredictor`` protocol (``stable_baselines3.common.type_aliases``)."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> tuple[Any, Any]: ...
