"""Everything that defines an episode of the tracking task, in one frozen dataclass.

:class:`TaskConfig` is consumed by the reference specification (:mod:`pendubot_env.reference`),
the single env, the batch and vector env, the SB3 ``VecEnv`` and the batched closed-loop
driver. The plant (:class:`~pendubot_env.params.PendubotParams`, torque limit included) and
the exosystem (:class:`~pendubot_env.params.ExosystemParams`) are separate objects, so that a
robustness study can change the plant while the task stays the same.

The compiled kernels take one float64 array built by :meth:`TaskConfig.kernel_record`; the
``REC_*`` constants name its entries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import as_state, check_horizon, check_int, check_positive

__all__ = [
    "HALF_PI",
    "Q1_OBS_HIGH",
    "Q1_OBS_LOW",
    "REC_ALPHA",
    "REC_AMPLITUDE",
    "REC_ANGLE_RANGE",
    "REC_COEFFS",
    "REC_DT",
    "REC_H",
    "REC_MAX_STEPS",
    "REC_PHASE_HI",
    "REC_PHASE_LO",
    "REC_POSTURE_GATE",
    "REC_POSTURE_SCALE",
    "REC_POSTURE_WEIGHT",
    "REC_Q1_BOUND",
    "REC_Q2_BOUND",
    "REC_SIZE",
    "REC_SUBSTEPS",
    "REC_TAU_MAX",
    "REC_TORQUE_WEIGHT",
    "REC_TRACKING_SCALE",
    "REC_TRACKING_WEIGHT",
    "REC_TRACKING_WIDE_SCALE",
    "REC_TRACKING_WIDE_WEIGHT",
    "REC_VELOCITY_RANGE",
    "V1_REWARD",
    "V2_REWARD",
    "VELOCITY_BOUND",
    "TaskConfig",
]

HALF_PI = 0.5 * math.pi
#: Observation clip bound of the joint velocities, rad/s (and the largest start velocity).
VELOCITY_BOUND = 40.0
#: Observation clip bounds of ``q1``, rad: pi/2 -+ pi, rounded to float32 (the observation's
#: dtype), so that clipping in float64 and casting lands exactly on the space's bounds.
Q1_OBS_LOW = float(np.float32(HALF_PI - math.pi))
Q1_OBS_HIGH = float(np.float32(HALF_PI + math.pi))

# The layout of TaskConfig.kernel_record: scalars first, then PendubotParams.coefficients.
(
    REC_DT,
    REC_H,
    REC_SUBSTEPS,
    REC_MAX_STEPS,
    REC_TAU_MAX,
    REC_ALPHA,
    REC_AMPLITUDE,
    REC_TRACKING_SCALE,
    REC_TORQUE_WEIGHT,
    REC_Q1_BOUND,
    REC_Q2_BOUND,
    REC_ANGLE_RANGE,
    REC_VELOCITY_RANGE,
    REC_PHASE_LO,
    REC_PHASE_HI,
    REC_TRACKING_WEIGHT,
    REC_TRACKING_WIDE_SCALE,
    REC_TRACKING_WIDE_WEIGHT,
    REC_POSTURE_SCALE,
    REC_POSTURE_WEIGHT,
    REC_POSTURE_GATE,
    REC_COEFFS,
) = range(22)
#: Length of the record: the 21 scalars and the 9 coefficients of the dynamics.
REC_SIZE = REC_COEFFS + 9


#: The reward weights of ``PendubotTrack-v1`` (the other fields keep the defaults, which are
#: v0's). The three positive terms weigh 1/3 each, so that the largest reward of a step is 1
#: (on the reference, link 2 vertical, no torque); the torque weight is v0's 0.01 scaled by
#: the same 1/3, so the reward is the one the PPO experiments of issue 15 measured (v0's
#: reward plus the posture and wide tracking terms, each of weight 1), divided by 3.
V1_REWARD: dict[str, float] = {
    "tracking_weight": 1.0 / 3.0,
    "tracking_wide_weight": 1.0 / 3.0,
    "posture_weight": 1.0 / 3.0,
    "torque_weight": 0.01 / 3.0,
}

#: The reward of ``PendubotTrack-v2``: v1's weights, with the tracking terms gated by the
#: posture kernel (``posture_gate``), so that tracking pays only while link 2 is vertical.
#: v1's discounted return (gamma 0.99) still ranks a perfectly tracking fall above a
#: balance 1 rad off the reference; v2's ranks it far below (``tests/test_reward_v2.py``).
V2_REWARD: dict[str, float | bool] = {**V1_REWARD, "posture_gate": True}


@dataclass(frozen=True)
class TaskConfig:
    """The task's settings: time step, episode length, reward weights, bounds, start.

    Parameters
    ----------
    dt : float
        Control period, s (> 0). The torque is held over it.
    substeps : int
        Classical RK4 steps per control period (>= 1).
    episode_duration : float
        Truncation time, s: ``max_episode_steps = max(1, round(episode_duration / dt))``.
    tracking_scale : float
        ``sigma`` of the tracking reward ``exp(-|q2 - w2| / sigma)``, rad (> 0).
    torque_weight : float
        ``lambda`` of the torque penalty ``-lambda a^2`` (>= 0).
    tracking_weight : float
        Weight of the tracking term (>= 0; 1 in v0).
    tracking_wide_scale, tracking_wide_weight : float
        Scale (rad, > 0) and weight (>= 0; 0 in v0) of the wide tracking term
        ``exp(-|q2 - w2| / tracking_wide_scale)``.
    posture_scale, posture_weight : float
        Scale (rad, > 0) and weight (>= 0; 0 in v0) of the posture term
        ``exp(-|q1 + q2 - pi/2| / posture_scale)``: link 2 vertical.
    posture_gate : bool
        Multiply both tracking terms by the posture kernel ``exp(-|q1 + q2 - pi/2| /
        posture_scale)`` (True in v2, False in v0 and v1): the output on the reference pays
        only with link 2 vertical.
    init_angle_range, init_velocity_range : float
        Half-widths of the uniform start around upright, rad and rad/s (>= 0; the angle
        range below pi/2 and below both bounds, the velocity range at most
        :data:`VELOCITY_BOUND`).
    phase_range : tuple of float
        ``(low, high)`` of the uniform initial exosystem phase, rad.
    q1_bound : float
        Termination when ``|q1 - pi/2| >= q1_bound`` (in (0, pi]).
    q2_bound : float
        Termination when ``|q2| >= q2_bound`` (in (0, pi/2], the paper's admissible region).

    Raises
    ------
    TypeError, ValueError
        For a wrong type or a value out of range, naming the field.
    """

    dt: float = 0.01
    substeps: int = 4
    episode_duration: float = 30.0
    tracking_scale: float = 0.1
    torque_weight: float = 0.01
    init_angle_range: float = 0.2
    init_velocity_range: float = 0.1
    phase_range: tuple[float, float] = field(default=(0.0, 2.0 * math.pi))
    q1_bound: float = HALF_PI
    q2_bound: float = HALF_PI
    tracking_weight: float = 1.0
    tracking_wide_scale: float = 0.5
    tracking_wide_weight: float = 0.0
    posture_scale: float = 0.3
    posture_weight: float = 0.0
    posture_gate: bool = False

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        put("dt", check_positive(self.dt, "dt"))
        put("substeps", check_int(self.substeps, "substeps"))
        put("episode_duration", check_positive(self.episode_duration, "episode_duration"))
        check_horizon(self.substeps, self.episode_duration)
        put("tracking_scale", check_positive(self.tracking_scale, "tracking_scale"))
        for name in ("torque_weight", "tracking_weight", "tracking_wide_weight", "posture_weight"):
            put(name, check_positive(getattr(self, name), name, strict=False))
        for name in ("tracking_wide_scale", "posture_scale"):
            put(name, check_positive(getattr(self, name), name))
        if not isinstance(self.posture_gate, bool | np.bool_):
            raise TypeError(f"posture_gate must be a bool, got {type(self.posture_gate).__name__}")
        put("posture_gate", bool(self.posture_gate))
        a = check_positive(self.init_angle_range, "init_angle_range", strict=False)
        v = check_positive(self.init_velocity_range, "init_velocity_range", strict=False)
        if a >= HALF_PI:
            raise ValueError(f"init_angle_range must be in [0, pi/2), got {self.init_angle_range}")
        if v > VELOCITY_BOUND:
            raise ValueError(f"init_velocity_range must be in [0, {VELOCITY_BOUND}], got {v}")
        put("init_angle_range", a)
        put("init_velocity_range", v)
        try:
            lo, hi = (float(x) for x in self.phase_range)
        except (TypeError, ValueError):
            raise TypeError("phase_range must be a pair of floats (low, high)") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"phase_range must be finite with low <= high, got {self.phase_range}")
        put("phase_range", (lo, hi))
        q1b = check_positive(self.q1_bound, "q1_bound")
        q2b = check_positive(self.q2_bound, "q2_bound")
        if q1b > math.pi:
            raise ValueError(f"q1_bound must be in (0, pi], got {self.q1_bound}")
        if q2b > HALF_PI:
            raise ValueError(
                f"q2_bound must be in (0, pi/2] (the paper's admissible region), got "
                f"{self.q2_bound}"
            )
        if a >= min(q1b, q2b):
            raise ValueError("init_angle_range must be smaller than q1_bound and q2_bound")
        put("q1_bound", q1b)
        put("q2_bound", q2b)

    # ------------------------------------------------------------------ derived
    @property
    def max_episode_steps(self) -> int:
        """Steps before truncation: ``max(1, round(episode_duration / dt))``."""
        return max(1, round(self.episode_duration / self.dt))

    @property
    def substep(self) -> float:
        """RK4 step size ``dt / substeps``, s."""
        return self.dt / self.substeps

    def replace(self, **changes: Any) -> TaskConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def kernel_record(self, params: PendubotParams, exo: ExosystemParams) -> NDArray[np.float64]:
        """The float64 record the compiled kernels read (layout: the ``REC_*`` constants).

        Parameters
        ----------
        params : PendubotParams
            The plant; its ``tau_max`` is the torque limit.
        exo : ExosystemParams
            The exosystem: ``alpha`` and the ``amplitude`` of the random start.

        Returns
        -------
        ndarray, shape (REC_SIZE,)
            Read-only.
        """
        if not isinstance(params, PendubotParams):
            raise TypeError(f"params must be a PendubotParams, got {type(params).__name__}")
        if not isinstance(exo, ExosystemParams):
            raise TypeError(f"exo must be an ExosystemParams, got {type(exo).__name__}")
        rec = np.empty(REC_SIZE)
        rec[REC_DT] = self.dt
        rec[REC_H] = self.substep
        rec[REC_SUBSTEPS] = self.substeps
        rec[REC_MAX_STEPS] = self.max_episode_steps
        rec[REC_TAU_MAX] = params.tau_max
        rec[REC_ALPHA] = exo.alpha
        rec[REC_AMPLITUDE] = exo.amplitude
        rec[REC_TRACKING_SCALE] = self.tracking_scale
        rec[REC_TORQUE_WEIGHT] = self.torque_weight
        rec[REC_Q1_BOUND] = self.q1_bound
        rec[REC_Q2_BOUND] = self.q2_bound
        rec[REC_ANGLE_RANGE] = self.init_angle_range
        rec[REC_VELOCITY_RANGE] = self.init_velocity_range
        rec[REC_PHASE_LO], rec[REC_PHASE_HI] = self.phase_range
        rec[REC_TRACKING_WEIGHT] = self.tracking_weight
        rec[REC_TRACKING_WIDE_SCALE] = self.tracking_wide_scale
        rec[REC_TRACKING_WIDE_WEIGHT] = self.tracking_wide_weight
        rec[REC_POSTURE_SCALE] = self.posture_scale
        rec[REC_POSTURE_WEIGHT] = self.posture_weight
        rec[REC_POSTURE_GATE] = 1.0 if self.posture_gate else 0.0
        rec[REC_COEFFS:] = params.coefficients
        rec.flags.writeable = False
        return rec

    # ------------------------------------------------------------------ start checks
    def check_start_state(
        self, value: Any, batch: tuple[int, ...] = (), name: str = "options['state']"
    ) -> NDArray[np.float64]:
        """A start state of shape ``(*batch, 4)`` inside the non-terminal region.

        Raises ``ValueError`` (naming ``name``) for a wrong shape, a non-finite value, a
        start on or beyond a termination bound, or a velocity beyond
        :data:`VELOCITY_BOUND`; ``TypeError`` for a non-numeric value.
        """
        x = as_state(value, name)
        if x.shape != (*batch, 4):
            raise ValueError(f"{name} must have shape {(*batch, 4)}, got {x.shape}")
        if np.any(np.abs(x[..., 1]) >= self.q2_bound) or np.any(
            np.abs(x[..., 0] - HALF_PI) >= self.q1_bound
        ):
            raise ValueError(
                f"{name} must start inside the non-terminal region "
                f"|q2| < {self.q2_bound:.4g}, |q1 - pi/2| < {self.q1_bound:.4g}; got {x}"
            )
        if np.any(np.abs(x[..., 2:]) > VELOCITY_BOUND):
            raise ValueError(f"{name} velocities must be within +-{VELOCITY_BOUND} rad/s")
        return x

    @staticmethod
    def check_exo_state(
        value: Any, batch: tuple[int, ...] = (), name: str = "options['exo_state']"
    ) -> NDArray[np.float64]:
        """An exosystem start of shape ``(*batch, 2)`` with norm (the amplitude) < pi/2."""
        w = as_state(value, name, size=2)
        if w.shape != (*batch, 2):
            raise ValueError(f"{name} must have shape {(*batch, 2)}, got {w.shape}")
        if np.any(np.hypot(w[..., 0], w[..., 1]) >= HALF_PI):
            raise ValueError(f"{name} must have norm (the reference amplitude) < pi/2, got {w}")
        return w
