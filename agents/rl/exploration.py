"""Late annealing of PPO's exploration noise: the ``exploration_anneal`` hyperparameter.

PPO learns the log standard deviation of its Gaussian policy with the rest of the network.
On PendubotTrack-v2 it falls from the entry's -0.27 to about -1.8 by the end of training (a
torque noise of 0.66 N m), while the learning rate decays to 0: the last updates are made on
rollouts whose noise makes the sampled policy's tracking error (about 1.7e-2 rad) swamp the
reward that precision would earn. Starting lower costs the early learning instead
(``log_std_init`` -2 succeeded on 0.53 of the nominal starts; docs/rl.md, "Precision").

``exploration_anneal: {start: S, from_log_std: A, final_log_std: B}`` takes the log std out of
the optimisation once the run's progress (env-steps done over the run's total, as SB3's
learning-rate schedules count it) reaches ``S``, and from then on sets it before every rollout
to the linear schedule from ``A`` at ``S`` to ``B`` at the end. The schedule is a function of
the progress alone, so a resumed run gets the same values as an uninterrupted one. For PPO's
state-independent Gaussian noise (not with ``use_sde``); its key is ours, not the Zoo's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["ExplorationAnneal", "ExplorationSchedule"]

_KEYS = ("start", "from_log_std", "final_log_std")


@dataclass(frozen=True)
class ExplorationSchedule:
    """When and how the log std is annealed (module docstring).

    Parameters
    ----------
    start : float
        Progress at which the log std stops being learned, in [0, 1).
    from_log_std, final_log_std : float
        The log std at ``start`` and at the end (finite; natural log of the std of the
        normalised action).
    """

    start: float
    from_log_std: float
    final_log_std: float

    def __post_init__(self) -> None:
        for name in _KEYS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"exploration_anneal.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"exploration_anneal.{name} must be finite, got {value}")
            object.__setattr__(self, name, float(value))
        if not 0.0 <= self.start < 1.0:
            raise ValueError(f"exploration_anneal.start must be in [0, 1), got {self.start}")

    @classmethod
    def from_hyperparam(cls, value: Any) -> ExplorationSchedule | None:
        """The schedule of a hyperparameter value (None: none); an unknown or missing key is a
        ``ValueError``."""
        if value is None:
            return None
        if not isinstance(value, Mapping):
            raise TypeError(f"exploration_anneal must be a mapping of {list(_KEYS)}, got {value!r}")
        unknown = set(value) - set(_KEYS)
        missing = [k for k in _KEYS if k not in value]
        if unknown or missing:
            raise ValueError(
                f"exploration_anneal takes exactly {list(_KEYS)}; unknown {sorted(unknown)}, "
                f"missing {missing}"
            )
        return cls(**{k: value[k] for k in _KEYS})

    def log_std_at(self, progress: float) -> float | None:
        """The log std at ``progress`` in [0, 1] (None before ``start``: still learned)."""
        if progress < self.start:
            return None
        frac = min(1.0, (progress - self.start) / (1.0 - self.start))
        return self.from_log_std + (self.final_log_std - self.from_log_std) * frac


class ExplorationAnneal(BaseCallback):
    """Applies an :class:`ExplorationSchedule` to a PPO model's ``policy.log_std`` at every
    rollout's start."""

    def __init__(self, schedule: ExplorationSchedule) -> None:
        super().__init__(verbose=0)
        self.schedule = schedule

    def _init_callback(self) -> None:
        log_std = getattr(self.model.policy, "log_std", None)
        if not isinstance(log_std, th.nn.Parameter) or getattr(self.model, "use_sde", False):
            raise ValueError(
                "exploration_anneal needs PPO's state-independent Gaussian noise "
                "(policy.log_std, no use_sde)"
            )

    def progress(self) -> float:
        """Env-steps done over the run's total (SB3's ``1 - progress_remaining``)."""
        total = max(1, int(getattr(self.model, "_total_timesteps", 0)))
        return min(1.0, self.model.num_timesteps / total)

    def _on_rollout_start(self) -> None:
        value = self.schedule.log_std_at(self.progress())
        if value is None:
            return
        log_std = self.model.policy.log_std
        assert isinstance(log_std, th.nn.Parameter)  # checked by _init_callback
        log_std.requires_grad_(False)  # no longer learned: Adam skips a parameter without grad
        with th.no_grad():
            log_std.fill_(value)

    def _on_step(self) -> bool:
        return True
