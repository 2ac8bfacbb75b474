"""A tolerance curriculum: the ``tolerance_curriculum`` hyperparameter.

The tracking term of the reward is ``exp(-|q2 - w2| / tracking_scale)`` (PendubotTrack-v2,
gated by the posture kernel). A wide kernel (the default 0.1 rad) pays for coarse tracking and
is learned fast; a narrow one pays only near the reference, so it rewards precision but gives
an untrained policy little to climb. Measured on CrossQ with its actor averaged (docs/rl.md,
"Precision"): the final models track at 6.5e-3 rad under 0.1 rad, 5.4e-3 under 0.03 and
1.5e-2 under 0.01, which learns slower and was still improving at 1M env-steps. dm_control's
``rewards.tolerance`` names the width a margin; a curriculum over it starts wide and narrows
as the policy improves. Narrowed from 0.03 to 0.01 rad over the last 0.6M of 1M env-steps,
CrossQ's final models were no more precise (6.5e-3 rad, five seeds).

``tolerance_curriculum: {start: S, from_tracking_scale: A, final_tracking_scale: B}`` keeps the
run's ``tracking_scale`` (its ``env_kwargs``' or the env id's) up to progress ``S`` (env-steps
done over the run's total, as SB3's learning-rate schedules count it), and from then on sets
the training env's ``tracking_scale`` before every rollout to the linear schedule from ``A`` at
``S`` to ``B`` at the end (:class:`agents.rl.schedules.LinearSchedule`). A function of the
progress alone, so that a resumed run gets the same values as an uninterrupted one. Only the
reward changes: the episodes go on (:meth:`pendubot_env.env.PendubotTrackEnv.set_reward`).

- The evaluation, its metrics (tracking error, success) and the early-stopping checkpoint do
  not read the reward, so they are the same whatever the kernel.
- An off-policy learner's replay buffer keeps the rewards with which its transitions were
  collected: with a 300000-transition buffer, a sample is on average 150000 env-steps old,
  so its kernel lags the schedule by that much. Our key, not the Zoo's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.rl.schedules import LinearSchedule, run_progress

__all__ = ["ToleranceCurriculum", "ToleranceSchedule", "reward_env"]


@dataclass(frozen=True)
class ToleranceSchedule(LinearSchedule):
    """When and how the tracking kernel narrows (module docstring).

    Parameters
    ----------
    start : float
        Progress from which the scale follows the schedule, in [0, 1).
    from_tracking_scale, final_tracking_scale : float
        The tracking kernel's scale at ``start`` and at the end, rad (> 0; set
        ``from_tracking_scale`` to the run's own for a continuous schedule).
    """

    KEY: ClassVar[str] = "tolerance_curriculum"
    NAMES: ClassVar[tuple[str, str, str]] = ("start", "from_tracking_scale", "final_tracking_scale")

    start: float
    from_tracking_scale: float
    final_tracking_scale: float

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in self.NAMES[1:]:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{self.KEY}.{name} must be > 0 rad, got {getattr(self, name)}")

    def scale_at(self, progress: float) -> float | None:
        """The tracking scale at ``progress`` in [0, 1] (None before ``start``: the run's)."""
        return self.at(progress)


def reward_env(venv: VecEnv) -> Any:
    """The env under ``venv``'s wrappers whose reward can be changed (its ``set_reward``:
    :class:`agents.rl.vec_env.PendubotSB3VecEnv`,
    :class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv`).

    Raises
    ------
    ValueError
        No env under the wrappers has ``set_reward``.
    """
    env: Any = venv
    while True:
        if callable(getattr(type(env), "set_reward", None)):
            return env
        if not isinstance(env, VecEnvWrapper):
            raise ValueError(
                "tolerance_curriculum needs a batched PendubotTrack training env (set_reward), "
                f"got {type(env).__name__}"
            )
        env = env.venv


class ToleranceCurriculum(BaseCallback):
    """Applies a :class:`ToleranceSchedule` to the training env's ``tracking_scale`` at every
    rollout's start (on-policy and off-policy learners alike).

    Attributes
    ----------
    scale : float or None
        The scale last applied (None: none yet, the run's own).
    """

    def __init__(self, schedule: ToleranceSchedule) -> None:
        super().__init__(verbose=0)
        self.schedule = schedule
        self.scale: float | None = None
        self._env: Any = None

    def _init_callback(self) -> None:
        self._env = reward_env(self.training_env)

    def _on_rollout_start(self) -> None:
        value = self.schedule.scale_at(run_progress(self.model))
        if value is None or value == self.scale:
            return
        self._env.set_reward(tracking_scale=value)
        self.scale = value
        self.logger.record("train/tracking_scale", value)

    def _on_step(self) -> bool:
        return True
