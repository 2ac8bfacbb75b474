"""Everything that defines an episode of the tracking task, in one frozen dataclass.

:class:`TaskConfig` is consumed by the reference specification (:mod:`pendubot_env.reference`),
the single env, the batch and vector env, the SB3 ``VecEnv`` and the batched closed-loop
driver. The plant (:class:`~pendubot_env.params.PendubotParams`, torque limit included) and
the exosystem (:class:`~pendubot_env.params.ExosystemParams`) are separate objects, so that a
robustness study can change the plant while the task stays the same.

Each field of :class:`TaskConfig` carries its unit, description and range
(:class:`FieldSpec`): they validate it, make it a keyword argument of the env and a line of
its docs, and place it in the one float64 array the compiled kernels read
(:meth:`TaskConfig.kernel_record`, laid out by :data:`RECORD_LAYOUT`, whose entries the
``REC_*`` constants name).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import as_state, check_horizon, check_int, check_positive, check_real

__all__ = [
    "HALF_PI",
    "Q1_OBS_HIGH",
    "Q1_OBS_LOW",
    "RECORD_LAYOUT",
    "REC_ALPHA",
    "REC_AMPLITUDE",
    "REC_COEFFICIENTS",
    "REC_DT",
    "REC_EPISODE_DURATION",
    "REC_INIT_ANGLE_RANGE",
    "REC_INIT_VELOCITY_RANGE",
    "REC_MAX_EPISODE_STEPS",
    "REC_PHASE_RANGE",
    "REC_POSTURE_GATE",
    "REC_POSTURE_SCALE",
    "REC_POSTURE_WEIGHT",
    "REC_Q1_BOUND",
    "REC_Q2_BOUND",
    "REC_SIZE",
    "REC_SUBSTEP",
    "REC_SUBSTEPS",
    "REC_TAU_MAX",
    "REC_TORQUE_WEIGHT",
    "REC_TRACKING_SCALE",
    "REC_TRACKING_WEIGHT",
    "REC_TRACKING_WIDE_SCALE",
    "REC_TRACKING_WIDE_WEIGHT",
    "REWARD_FIELDS",
    "V1_REWARD",
    "V2_REWARD",
    "VELOCITY_BOUND",
    "FieldSpec",
    "TaskConfig",
    "default_text",
    "task_fields",
]

HALF_PI = 0.5 * math.pi
#: Observation clip bound of the joint velocities, rad/s (and the largest start velocity).
VELOCITY_BOUND = 40.0
#: Observation clip bounds of ``q1``, rad: pi/2 -+ pi, rounded to float32 (the observation's
#: dtype), so that clipping in float64 and casting lands exactly on the space's bounds.
Q1_OBS_LOW = float(np.float32(HALF_PI - math.pi))
Q1_OBS_HIGH = float(np.float32(HALF_PI + math.pi))

#: The reward weights of ``PendubotTrack-v1`` (the other fields keep the defaults, which are
#: v0's). The three positive terms weigh 1/3 each, so that the largest reward of a step is 1
#: (on the reference, link 2 vertical, no torque); the torque weight is v0's 0.01 scaled by
#: the same 1/3, so the reward is the one the PPO experiments that designed v1 measured (v0's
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
class FieldSpec:
    """What a :class:`TaskConfig` field means and which values it takes (its ``metadata``).

    The fields of :class:`TaskConfig` are the single source of the task's settings: their
    specs validate them, give the env its keyword arguments and the table of its docstring,
    and lay out the kernel record (:data:`RECORD_LAYOUT`).

    Parameters
    ----------
    unit : str
        SI unit of the value (``"-"`` for none).
    description : str
        One line for the docs (numpydoc and the env's table).
    kind : {"real", "int", "bool", "pair"}
        A finite real, an integer, a bool, or a pair of finite reals ``(low, high)`` with
        ``low <= high``.
    low, high : float
        Bounds of a ``"real"`` (or the smallest ``"int"``); infinite for none.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    bounds : str
        The range as written in messages and docs, e.g. ``"(0, pi]"``; derived from the
        bounds if empty.
    """

    unit: str
    description: str
    kind: str = "real"
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    bounds: str = ""

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"kind must be one of {_KINDS}, got {self.kind!r}")
        if not self.bounds:
            text = "True or False"
            if self.kind in ("real", "int"):
                lo = "(" if self.low_open else "["
                hi = ")" if self.high_open or self.high == math.inf else "]"
                text = f"{lo}{_number_text(self.low)}, {_number_text(self.high)}{hi}"
            object.__setattr__(self, "bounds", text)

    @property
    def width(self) -> int:
        """Entries of the kernel record the value takes (2 for a pair, else 1)."""
        return 2 if self.kind == "pair" else 1

    def check(self, value: Any, name: str) -> Any:
        """``value`` validated and normalised (float, int, bool or a pair of floats).

        Raises ``TypeError`` for a wrong type and ``ValueError`` for a value out of range,
        both naming ``name``.
        """
        if self.kind == "bool":
            if not isinstance(value, bool | np.bool_):
                raise TypeError(f"{name} must be a bool, got {type(value).__name__}")
            return bool(value)
        if self.kind == "int":
            return check_int(value, name, minimum=int(self.low))
        if self.kind == "pair":
            try:
                lo, hi = (float(x) for x in value)
            except (TypeError, ValueError):
                raise TypeError(f"{name} must be a pair of floats (low, high)") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name} must be finite with low <= high, got {value}")
            return (lo, hi)
        if self.low == 0.0 and self.high == math.inf:  # the common case, check_positive's words
            return check_positive(value, name, strict=self.low_open)
        v = check_real(value, name)
        below = v <= self.low if self.low_open else v < self.low
        above = v >= self.high if self.high_open else v > self.high
        if below or above:
            raise ValueError(f"{name} must be in {self.bounds}, got {value}")
        return v


_KINDS = ("real", "int", "bool", "pair")


def _number_text(x: float) -> str:
    """``x`` as the docs write it: pi/2, pi, 2 pi, inf, or the shortest repr."""
    for value, text in ((HALF_PI, "pi/2"), (math.pi, "pi"), (2.0 * math.pi, "2 pi")):
        if x == value:
            return text
    return "inf" if x == math.inf else f"{x:g}"


def _task_field(default: Any, unit: str, description: str, **spec: Any) -> Any:
    """A :class:`TaskConfig` field: its default and its :class:`FieldSpec`."""
    return field(default=default, metadata={"spec": FieldSpec(unit, description, **spec)})


_POSITIVE = {"low": 0.0, "low_open": True}
_NON_NEGATIVE = {"low": 0.0}


@dataclass(frozen=True)
class TaskConfig:
    """The task's settings: time step, episode length, reward weights, bounds, start.

    Every field carries a :class:`FieldSpec` (unit, description, range) in its metadata;
    the Parameters below are generated from them, as are the env's keyword arguments
    (:func:`pendubot_env.env.task_spec`), the table of its docstring and the kernel record
    (:data:`RECORD_LAYOUT`). A new field is one line here (and its use).

    Raises
    ------
    TypeError, ValueError
        For a wrong type or a value out of range, naming the field.
    """

    dt: float = _task_field(0.01, "s", "Control period; the torque is held over it", **_POSITIVE)
    substeps: int = _task_field(4, "-", "Classical RK4 steps per control period", kind="int",
                                low=1)  # fmt: skip
    episode_duration: float = _task_field(
        30.0, "s", "Truncation time: max_episode_steps = max(1, round(episode_duration / dt))",
        **_POSITIVE,
    )  # fmt: skip
    tracking_scale: float = _task_field(
        0.1, "rad", "Scale sigma of the tracking term exp(-abs(q2 - w2) / sigma)", **_POSITIVE
    )
    torque_weight: float = _task_field(
        0.01, "-", "Weight lambda of the torque penalty -lambda a^2", **_NON_NEGATIVE
    )
    init_angle_range: float = _task_field(
        0.2, "rad", "Half-width of the uniform start of q1 - pi/2 and q2 (below both bounds)",
        low=0.0, high=HALF_PI, high_open=True,
    )  # fmt: skip
    init_velocity_range: float = _task_field(
        0.1, "rad/s", "Half-width of the uniform start of dq1 and dq2", low=0.0,
        high=VELOCITY_BOUND,
    )  # fmt: skip
    phase_range: tuple[float, float] = _task_field(
        (0.0, 2.0 * math.pi), "rad", "Low and high of the uniform initial exosystem phase",
        kind="pair", bounds="finite, low <= high",
    )  # fmt: skip
    q1_bound: float = _task_field(
        HALF_PI, "rad", "Termination when abs(q1 - pi/2) >= q1_bound", low=0.0, low_open=True,
        high=math.pi,
    )  # fmt: skip
    q2_bound: float = _task_field(
        HALF_PI, "rad", "Termination when abs(q2) >= q2_bound (the paper's admissible region)",
        low=0.0, low_open=True, high=HALF_PI,
    )  # fmt: skip
    tracking_weight: float = _task_field(
        1.0, "-", "Weight of the tracking term (1 in v0)", **_NON_NEGATIVE
    )
    tracking_wide_scale: float = _task_field(
        0.5, "rad", "Scale of the wide tracking term exp(-abs(q2 - w2) / scale)", **_POSITIVE
    )
    tracking_wide_weight: float = _task_field(
        0.0, "-", "Weight of the wide tracking term (0 in v0)", **_NON_NEGATIVE
    )
    posture_scale: float = _task_field(
        0.3, "rad", "Scale of the posture term exp(-abs(q1 + q2 - pi/2) / scale): link 2 vertical",
        **_POSITIVE,
    )  # fmt: skip
    posture_weight: float = _task_field(
        0.0, "-", "Weight of the posture term (0 in v0)", **_NON_NEGATIVE
    )
    posture_gate: bool = _task_field(
        False, "-", "Multiply both tracking terms by the posture kernel (True in v2)",
        kind="bool",
    )  # fmt: skip

    def __post_init__(self) -> None:
        for f in fields(self):
            value = f.metadata["spec"].check(getattr(self, f.name), f.name)
            object.__setattr__(self, f.name, value)
        check_horizon(self.substeps, self.episode_duration)
        if self.init_angle_range >= min(self.q1_bound, self.q2_bound):
            raise ValueError("init_angle_range must be smaller than q1_bound and q2_bound")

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

    def with_reward(self, **changes: Any) -> TaskConfig:
        """A copy with some of the reward's fields (:data:`REWARD_FIELDS`) changed, validated
        again: the settings a running episode can take from one step to the next.

        Raises
        ------
        ValueError
            A key that is not a reward field (naming it), or a value out of its range.
        TypeError
            A value of the wrong type.
        """
        other = sorted(set(changes) - set(REWARD_FIELDS))
        if other:
            raise ValueError(
                f"only the reward's fields {list(REWARD_FIELDS)} can change between steps, "
                f"got {other}"
            )
        return self.replace(**changes)

    def kernel_record(self, params: PendubotParams, exo: ExosystemParams) -> NDArray[np.float64]:
        """The float64 record the compiled kernels read (layout: :data:`RECORD_LAYOUT`).

        Every field in its order (a bool as 0 or 1, a pair in two entries), then the
        derived values (``substep``, ``max_episode_steps``), the plant's ``tau_max``, the
        exosystem's ``alpha`` and ``amplitude``, and the plant's nine coefficients.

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
        for f in fields(self):
            offset, width = RECORD_LAYOUT[f.name]
            rec[offset : offset + width] = getattr(self, f.name)
        for name, value in (
            ("substep", self.substep),
            ("max_episode_steps", self.max_episode_steps),
            ("tau_max", params.tau_max),
            ("alpha", exo.alpha),
            ("amplitude", exo.amplitude),
            ("coefficients", params.coefficients),
        ):
            offset, width = RECORD_LAYOUT[name]
            rec[offset : offset + width] = value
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


def _record_layout() -> dict[str, tuple[int, int]]:
    """``{name: (offset, width)}`` of :meth:`TaskConfig.kernel_record`, from the fields."""
    entries = [(f.name, f.metadata["spec"].width) for f in fields(TaskConfig)]
    entries += [(name, 1) for name in ("substep", "max_episode_steps", "tau_max", "alpha",
                                       "amplitude")]  # fmt: skip
    entries.append(("coefficients", len(PendubotParams().coefficients)))  # last: see REC_SIZE
    layout, offset = {}, 0
    for name, width in entries:
        layout[name] = (offset, width)
        offset += width
    return layout


#: The fields of :class:`TaskConfig` that only the reward reads (the env's Rewards): the
#: dynamics, the observation, the episode's end and the start do not depend on them, so they
#: can change between two steps of an episode (:meth:`TaskConfig.with_reward`).
REWARD_FIELDS: tuple[str, ...] = (
    "tracking_scale",
    "torque_weight",
    "tracking_weight",
    "tracking_wide_scale",
    "tracking_wide_weight",
    "posture_scale",
    "posture_weight",
    "posture_gate",
)

#: Where each value sits in :meth:`TaskConfig.kernel_record`: ``{name: (offset, width)}``,
#: the fields of :class:`TaskConfig` in their order, then the derived values, the plant's
#: ``tau_max``, the exosystem's ``alpha`` and ``amplitude``, and the plant's coefficients.
#: The kernels read it through the ``REC_*`` constants below: module-level ints, which numba
#: compiles in as constants. They are computed from the fields of this file, so the kernel
#: cache, which is stamped with this file's source (:mod:`pendubot_env._kernels.cache`),
#: follows any change of the layout.
RECORD_LAYOUT: dict[str, tuple[int, int]] = _record_layout()
# One name per entry, REC_ + the name in capitals (tests/test_env.py checks every field has
# its constant and that it is the layout's offset); a pair's low is at the offset, its high
# at the offset + 1.
REC_DT = RECORD_LAYOUT["dt"][0]
REC_SUBSTEPS = RECORD_LAYOUT["substeps"][0]
REC_EPISODE_DURATION = RECORD_LAYOUT["episode_duration"][0]
REC_TRACKING_SCALE = RECORD_LAYOUT["tracking_scale"][0]
REC_TORQUE_WEIGHT = RECORD_LAYOUT["torque_weight"][0]
REC_INIT_ANGLE_RANGE = RECORD_LAYOUT["init_angle_range"][0]
REC_INIT_VELOCITY_RANGE = RECORD_LAYOUT["init_velocity_range"][0]
REC_PHASE_RANGE = RECORD_LAYOUT["phase_range"][0]
REC_Q1_BOUND = RECORD_LAYOUT["q1_bound"][0]
REC_Q2_BOUND = RECORD_LAYOUT["q2_bound"][0]
REC_TRACKING_WEIGHT = RECORD_LAYOUT["tracking_weight"][0]
REC_TRACKING_WIDE_SCALE = RECORD_LAYOUT["tracking_wide_scale"][0]
REC_TRACKING_WIDE_WEIGHT = RECORD_LAYOUT["tracking_wide_weight"][0]
REC_POSTURE_SCALE = RECORD_LAYOUT["posture_scale"][0]
REC_POSTURE_WEIGHT = RECORD_LAYOUT["posture_weight"][0]
REC_POSTURE_GATE = RECORD_LAYOUT["posture_gate"][0]
REC_SUBSTEP = RECORD_LAYOUT["substep"][0]
REC_MAX_EPISODE_STEPS = RECORD_LAYOUT["max_episode_steps"][0]
REC_TAU_MAX = RECORD_LAYOUT["tau_max"][0]
REC_ALPHA = RECORD_LAYOUT["alpha"][0]
REC_AMPLITUDE = RECORD_LAYOUT["amplitude"][0]
REC_COEFFICIENTS = RECORD_LAYOUT["coefficients"][0]
#: Length of the record.
REC_SIZE = sum(RECORD_LAYOUT["coefficients"])


def task_fields() -> tuple[tuple[str, Any, FieldSpec], ...]:
    """``(name, default, spec)`` of every :class:`TaskConfig` field, in order."""
    return tuple((f.name, f.default, f.metadata["spec"]) for f in fields(TaskConfig))


def default_text(value: Any) -> str:
    """A field's default as the docs write it (``pi/2``, ``(0, 2 pi)``, ``False``)."""
    if isinstance(value, tuple):
        return "(" + ", ".join(_number_text(v) for v in value) + ")"
    if isinstance(value, bool | int):
        return repr(value)
    return _number_text(value)


def _parameters_section() -> str:
    """The numpydoc Parameters of :class:`TaskConfig`, from the field specs."""
    lines = ["", "    Parameters", "    ----------"]
    for name, default, spec in task_fields():
        kind = {"real": "float", "int": "int", "bool": "bool", "pair": "tuple of float"}
        lines.append(f"    {name} : {kind[spec.kind]}")
        lines.append(f"        {spec.description}.")
        unit = "none" if spec.unit == "-" else spec.unit
        default_str = default_text(default)
        lines.append(f"        Unit: {unit}. Range: {spec.bounds}. Default: {default_str}.")
    return "\n".join(lines) + "\n"


TaskConfig.__doc__ = (TaskConfig.__doc__ or "").replace(
    "\n    Raises\n", _parameters_section() + "\n    Raises\n", 1
)
