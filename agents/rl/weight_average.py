"""Weight averaging of an off-policy actor: the ``weight_average`` hyperparameter.

An off-policy actor's held-out tracking error swings from one evaluation to the next, and the
final model is one draw from that swing (docs/rl.md, "Precision"). Averaging the actor's
weights over the end of training, as stochastic weight averaging does (Izmailov et al.,
2018, "Averaging weights leads to wider optima and better generalization"; for deep RL,
Nikishin et al., 2018, "Improving stability in deep reinforcement learning with weight
averaging"), gives a policy at the centre of the iterates the swing visits, instead of one of
them.

``weight_average: {start: S, every: K}`` keeps, from the run's progress ``S`` on (env-steps done
over the run's total, as SB3's learning-rate schedules count it), the running mean of the
actor's weights, sampled once every ``K`` env-steps: the uniform average of the iterates at
those steps. The critic, the optimisers and the training itself are not touched: the learner
goes on from its own weights, and only what is evaluated changes.

- Every held-out evaluation of the run from ``S`` on, and the ``best_model.zip`` it may save,
  is of the average (:meth:`WeightAverage.averaged`), so that the evaluation curve and the
  early-stopping checkpoint are of the policy the run ships.
- At the end of training the average replaces the actor's weights, so that ``model.zip`` and
  the final evaluation are of the average.
- A checkpoint holds the average and its sample count (:meth:`WeightAverage.state`), and a
  resumed run goes on with them (:meth:`WeightAverage.restore`): the same average as an
  uninterrupted run, up to the samples of the rollout that the interruption discarded.

``weight_average: {start: S, every: K, freeze_normalization: true}`` also stops updating the
run's observation (and return) normalisation from the first sample on (``VecNormalize``'s
``training`` off, as behaviour cloning's ``freeze_normalization`` does). With normalisation
an actor's weights are a function of normalised inputs, and the statistics that normalise
them go on moving while the weights are averaged: between 0.65M and 1M env-steps of a CrossQ
run the standard deviations of the velocities and of the sliding feature fell by 11-13 %.
Every sample of the average is then fitted to another input scaling than the one it is
evaluated with. Frozen, the samples and the evaluations share one. The learner trains on under
the frozen statistics; the run's ``vecnormalize.pkl`` and every saved model keep them.

The averaged leaves are the actor's floating-point ones: its parameters and, for CrossQ's
batch renormalisation, the running mean and variance that it uses in evaluation (SBX:
:func:`agents.policies.sbx_models.actor_weights`; SB3 and sb3-contrib: ``policy.actor``'s
``state_dict``). Averages are float64 and cast to the actor's dtype when applied. For the
learners with a separate actor (SAC, TD3, TQC, CrossQ, on either back-end); our key, not the
Zoo's.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, ClassVar, Self

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from agents.rl.schedules import run_progress

__all__ = ["WeightAverage", "WeightAverageSchedule", "actor_weights", "set_actor_weights"]

#: The checkpoint's array names of the sample count and of the steps of the first and the
#: latest sample (:meth:`WeightAverage.summary`'s keys); the average's own are ``"avg/" + leaf``.
_SAMPLES, _FIRST, _LAST = "samples", "first", "last"
#: ... and of the env-step at which the normalisation was frozen (``freeze_normalization``)
_FROZEN = "normalization_frozen"
_PREFIX = "avg/"


@dataclass(frozen=True)
class WeightAverageSchedule:
    """When the actor's weights are averaged (module docstring).

    Parameters
    ----------
    start : float
        Progress from which the weights are sampled, in [0, 1).
    every : int
        Env-steps between two samples, >= 1 (a sample is taken at the first step at least
        ``every`` env-steps after the previous one).
    freeze_normalization : bool, optional
        Stop updating the run's normalisation statistics from ``start`` on (module
        docstring); False by default.
    """

    KEY: ClassVar[str] = "weight_average"
    #: the keys of the hyperparameter: required, then optional
    REQUIRED: ClassVar[tuple[str, ...]] = ("start", "every")
    OPTIONAL: ClassVar[tuple[str, ...]] = ("freeze_normalization",)

    start: float
    every: int
    freeze_normalization: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.start, bool) or not isinstance(self.start, int | float):
            raise TypeError(f"{self.KEY}.start must be a number, got {self.start!r}")
        if not (math.isfinite(self.start) and 0.0 <= self.start < 1.0):
            raise ValueError(f"{self.KEY}.start must be in [0, 1), got {self.start!r}")
        if isinstance(self.every, bool) or not isinstance(self.every, int):
            raise TypeError(f"{self.KEY}.every must be an integer, got {self.every!r}")
        if self.every < 1:
            raise ValueError(f"{self.KEY}.every must be >= 1 env-step, got {self.every}")
        if not isinstance(self.freeze_normalization, bool):
            raise TypeError(
                f"{self.KEY}.freeze_normalization must be true or false, "
                f"got {self.freeze_normalization!r}"
            )

    @classmethod
    def from_hyperparam(cls, value: Any) -> Self | None:
        """The schedule of a ``weight_average`` hyperparameter (None: off).

        Raises
        ------
        TypeError, ValueError
            ``value`` is not a mapping of ``start``, ``every`` and optionally
            ``freeze_normalization``, or one is out of range.
        """
        if value is None:
            return None
        if not isinstance(value, Mapping):
            raise TypeError(f"{cls.KEY} must be a mapping of ['start', 'every'], got {value!r}")
        unknown = sorted(set(value) - set(cls.REQUIRED) - set(cls.OPTIONAL))
        missing = [k for k in cls.REQUIRED if k not in value]
        if unknown or missing:
            raise ValueError(
                f"{cls.KEY} takes {list(cls.REQUIRED)} and optionally {list(cls.OPTIONAL)}; "
                f"unknown {unknown}, missing {missing}"
            )
        return cls(**{k: value[k] for k in (*cls.REQUIRED, *cls.OPTIONAL) if k in value})


def _is_sbx(model: Any) -> bool:
    return hasattr(model.policy, "actor_state")


def _torch_actor(model: Any) -> th.nn.Module:
    actor = getattr(model.policy, "actor", None)
    if not isinstance(actor, th.nn.Module):
        raise ValueError(
            f"weight_average needs a policy with a separate actor (SAC, TD3, TQC, CrossQ), "
            f"not {type(model).__name__}"
        )
    return actor


def actor_weights(model: Any) -> dict[str, np.ndarray]:
    """The actor's floating-point weights as float64 copies, by name (SBX: as
    :func:`agents.policies.sbx_models.actor_weights`; SB3: ``policy.actor``'s
    ``state_dict`` keys).

    Raises
    ------
    ValueError
        The model's policy has no separate actor (PPO's shares its network with the value).
    """
    if _is_sbx(model):
        from agents.policies.sbx_models import actor_weights as sbx_weights  # imports jax

        return sbx_weights(model)
    state = _torch_actor(model).state_dict()
    return {
        k: v.detach().cpu().numpy().astype(np.float64)
        for k, v in state.items()
        if v.is_floating_point()
    }


def set_actor_weights(model: Any, weights: Mapping[str, np.ndarray]) -> None:
    """Put ``weights`` (as :func:`actor_weights` returns them) into the model's actor, each
    cast to its leaf's dtype; every other state of the model is kept.

    Raises
    ------
    ValueError
        ``weights`` has other names or shapes than the actor's.
    """
    if _is_sbx(model):
        from agents.policies.sbx_models import set_actor_weights as sbx_set  # imports jax

        sbx_set(model, weights)
        return
    actor = _torch_actor(model)
    state = actor.state_dict()
    floating = {k for k, v in state.items() if v.is_floating_point()}
    if set(weights) != floating:
        odd = sorted(set(weights) ^ floating)[:3]
        raise ValueError(f"the weights are for another actor (keys {odd} differ)")
    new = dict(state)
    for k in floating:
        value = np.asarray(weights[k])
        if value.shape != tuple(state[k].shape):
            raise ValueError(f"{k} has shape {value.shape}, the actor's {tuple(state[k].shape)}")
        new[k] = th.as_tensor(value, dtype=state[k].dtype, device=state[k].device)
    actor.load_state_dict(new)


class WeightAverage(BaseCallback):
    """Keeps the running mean of the actor's weights from ``schedule.start`` on, and puts it
    into the actor at the end of training (module docstring).

    Parameters
    ----------
    schedule : WeightAverageSchedule

    Notes
    -----
    A checkpoint is of the run at a rollout's start (:mod:`agents.rl.checkpoint`): one written
    while a rollout is collected (an interruption) discards that rollout's transitions, and the
    resumed run collects it again. :meth:`state` is then the average as it was at that
    rollout's start, so that the samples of the discarded steps are not counted twice.
    """

    def __init__(self, schedule: WeightAverageSchedule) -> None:
        super().__init__(verbose=0)
        self.schedule = schedule
        #: the running mean (float64), None before the first sample
        self.average: dict[str, np.ndarray] | None = None
        self.samples = 0
        #: env-steps of the first and of the latest sample (-1: none yet)
        self.first_sample = -1
        self.last_sample = -1
        #: env-steps when the normalisation was frozen (``freeze_normalization``; -1: not yet)
        self.frozen_at = -1
        #: whether the average has replaced the actor's weights (the end of training)
        self.applied = False
        self._in_rollout = False
        self._at_rollout_start: dict[str, np.ndarray] | None = None

    def _init_callback(self) -> None:
        actor_weights(self.model)  # a ValueError now, not at the first sample
        if self.schedule.freeze_normalization and self.model.get_vec_normalize_env() is None:
            raise ValueError(
                f"{self.schedule.KEY}.freeze_normalization needs a normalised run (normalize)"
            )

    def _freeze(self, steps: int) -> None:
        """Stop the normalisation's statistics (``freeze_normalization``), at ``steps``. A
        resumed run needs no call: its checkpoint's ``VecNormalize`` is restored frozen
        (:func:`agents.rl.checkpoint.load_checkpoint`) and :meth:`restore` sets
        :attr:`frozen_at`."""
        vn = self.model.get_vec_normalize_env()
        assert vn is not None  # checked in _init_callback
        vn.training = False
        self.frozen_at = steps

    def _on_rollout_start(self) -> None:
        self._in_rollout, self._at_rollout_start = True, None

    def _on_rollout_end(self) -> None:
        self._in_rollout, self._at_rollout_start = False, None

    def _on_step(self) -> bool:
        model: Any = self.model
        steps = int(model.num_timesteps)
        if run_progress(model) < self.schedule.start:
            return True
        due = self.last_sample < 0 or steps - self.last_sample >= self.schedule.every
        freezing = self.schedule.freeze_normalization and self.frozen_at < 0
        if not (due or freezing):
            return True
        if self._in_rollout and self._at_rollout_start is None:
            self._at_rollout_start = self._state()  # before this rollout changes it
        if freezing:
            self._freeze(steps)
        if not due:
            return True
        self.add(actor_weights(model))
        if self.first_sample < 0:
            self.first_sample = steps
        self.last_sample = steps
        return True

    def add(self, weights: Mapping[str, np.ndarray]) -> None:
        """One more sample into the running mean."""
        self.samples += 1
        if self.average is None:
            self.average = {k: np.array(v, dtype=np.float64) for k, v in weights.items()}
            return
        for k, v in weights.items():
            self.average[k] += (np.asarray(v, dtype=np.float64) - self.average[k]) / self.samples

    def _on_training_end(self) -> None:
        if self.average is not None and not self.applied:
            set_actor_weights(self.model, self.average)
            self.applied = True

    @contextmanager
    def averaged(self) -> Iterator[None]:
        """A context in which the actor holds the average (once there is one, and until the
        end of training puts it there for good); its own weights are put back on leaving."""
        if self.average is None or self.applied or self.model is None:
            yield
            return
        own = actor_weights(self.model)
        set_actor_weights(self.model, self.average)
        try:
            yield
        finally:
            set_actor_weights(self.model, own)

    def summary(self) -> dict[str, int]:
        """The sample count and the env-steps of the first and the latest sample (-1: none),
        as ``summary.json`` records them; with ``freeze_normalization``, also the env-step at
        which the normalisation was frozen (``normalization_frozen``, -1: not yet)."""
        out = {"samples": self.samples, "first": self.first_sample, "last": self.last_sample}
        if self.schedule.freeze_normalization:
            out[_FROZEN] = self.frozen_at
        return out

    def _state(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v) for k, v in self.summary().items()}
        for k, v in (self.average or {}).items():
            out[_PREFIX + k] = v.copy()
        return out

    def state(self) -> dict[str, np.ndarray]:
        """The arrays a checkpoint keeps (:meth:`restore` reads them back): the average, the
        sample count and the steps of the first and latest sample; during a rollout, as they
        were at its start (see the Notes)."""
        if self._in_rollout and self._at_rollout_start is not None:
            return self._at_rollout_start
        return self._state()

    def restore(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Go on from a checkpoint's :meth:`state` (nothing in it: from no sample)."""
        if _SAMPLES not in arrays:
            return
        self.samples = int(arrays[_SAMPLES])
        self.first_sample = int(arrays[_FIRST])
        self.last_sample = int(arrays[_LAST])
        if _FROZEN in arrays:
            self.frozen_at = int(arrays[_FROZEN])
        avg = {
            k[len(_PREFIX) :]: np.array(v, np.float64)
            for k, v in arrays.items()
            if k.startswith(_PREFIX)
        }
        self.average = avg if self.samples > 0 else None
