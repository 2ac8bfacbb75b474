"""Late annealing of the exploration noise: the ``exploration_anneal`` (PPO) and
``entropy_anneal`` (SAC, TQC, CrossQ) hyperparameters.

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

The maximum-entropy learners set their noise through a target instead: with ``ent_coef:
auto`` the temperature is learned so that the policy's entropy stays near
``target_entropy`` (``auto``: minus the action's dimension, -1 here, a pre-squash standard
deviation of about 0.09 of the torque range). ``entropy_anneal: {start: S,
from_target_entropy: A, final_target_entropy: B}`` keeps the target at its value up to
progress ``S`` and from then on sets ``model.target_entropy`` before every rollout to the
linear schedule from ``A`` to ``B``, so that the policy the critic is learned for, and the
actor's objective, approach the deterministic policy that is evaluated. Both SB3 (SAC, TQC,
CrossQ) and SBX read ``target_entropy`` at each update (SBX passes it to its compiled update
as a traced value). A function of the progress alone, as above; our key, not the Zoo's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from agents.rl.schedules import LinearSchedule, run_progress

__all__ = [
    "EntropyAnneal",
    "EntropySchedule",
    "ExplorationAnneal",
    "ExplorationSchedule",
]


@dataclass(frozen=True)
class ExplorationSchedule(LinearSchedule):
    """When and how the log std is annealed (module docstring).

    Parameters
    ----------
    start : float
        Progress at which the log std stops being learned, in [0, 1).
    from_log_std, final_log_std : float
        The log std at ``start`` and at the end (finite; natural log of the std of the
        normalised action).
    """

    KEY: ClassVar[str] = "exploration_anneal"
    NAMES: ClassVar[tuple[str, str, str]] = ("start", "from_log_std", "final_log_std")

    start: float
    from_log_std: float
    final_log_std: float

    def log_std_at(self, progress: float) -> float | None:
        """The log std at ``progress`` in [0, 1] (None before ``start``: still learned)."""
        return self.at(progress)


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
        return run_progress(self.model)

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


@dataclass(frozen=True)
class EntropySchedule(LinearSchedule):
    """When and how the entropy target is annealed (module docstring).

    Parameters
    ----------
    start : float
        Progress from which the target follows the schedule, in [0, 1).
    from_target_entropy, final_target_entropy : float
        The target at ``start`` and at the end, nats of the squashed policy (finite; set
        ``from_target_entropy`` to the run's own target, -1 for ``auto`` here, for a
        continuous schedule).
    """

    KEY: ClassVar[str] = "entropy_anneal"
    NAMES: ClassVar[tuple[str, str, str]] = ("start", "from_target_entropy", "final_target_entropy")

    start: float
    from_target_entropy: float
    final_target_entropy: float

    def target_at(self, progress: float) -> float | None:
        """The target entropy at ``progress`` in [0, 1] (None before ``start``: the run's)."""
        return self.at(progress)


class EntropyAnneal(BaseCallback):
    """Applies an :class:`EntropySchedule` to a maximum-entropy model's ``target_entropy`` at
    every rollout's start (SB3's and SBX's SAC, TQC and CrossQ with a learned temperature)."""

    def __init__(self, schedule: EntropySchedule) -> None:
        super().__init__(verbose=0)
        self.schedule = schedule

    def _init_callback(self) -> None:
        target = getattr(self.model, "target_entropy", None)
        if isinstance(target, bool) or not isinstance(target, int | float | np.floating):
            raise ValueError(
                "entropy_anneal needs a learned temperature (ent_coef: auto) and its "
                f"target_entropy, got target_entropy {target!r}"
            )

    def _on_rollout_start(self) -> None:
        value = self.schedule.target_at(run_progress(self.model))
        if value is None:
            return
        model: Any = self.model  # SAC, TQC or CrossQ (checked by _init_callback)
        # the same type as the model's own (SBX: a float32 scalar), so that its compiled
        # update sees an argument of the same type and is not traced again
        model.target_entropy = type(model.target_entropy)(value)

    def _on_step(self) -> bool:
        return True
