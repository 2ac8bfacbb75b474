r"""The tracking task as plain numpy: the executable specification of ``PendubotTrack-v0/v1/v2``.

Pure functions of a :class:`TaskState`, an action and the :class:`~pendubot_env.config.TaskConfig`,
in the style of Gymnasium's functional environments. Every array may carry leading batch
dimensions (one row per episode). Nothing here is compiled, cached or optimised: the single env,
the vector env, the SB3 ``VecEnv`` and the batched closed loop all run the compiled kernel of
:mod:`pendubot_env._kernels.task`, and the tests (``tests/test_reference.py``) check each of them
against these functions step by step, over long random-action runs with resets, on several
plants. **A change to the task starts here**; the failing tests then name the kernel to follow.

One control period (:func:`step`):

1. the action is clipped to [-1, 1] and the torque ``tau = tau_max a`` is held for ``dt``;
2. the plant is integrated by ``substeps`` classical RK4 steps (:func:`integrate`); a
   non-finite result keeps the previous state and ends the episode (code 3);
3. the exosystem is propagated exactly: ``w(k dt) = R(alpha k dt) w(0)`` (:func:`exosystem`);
4. the reward is the sum of the terms of :func:`reward_terms`: with ``e = q2 - w2`` and the
   posture error ``p = q1 + q2 - pi/2`` (link 2's angle from the vertical),
   :math:`c_n e^{-|e|/\sigma} + c_w e^{-|e|/\sigma_w} + c_p e^{-|p|/\sigma_p} - \lambda a^2`
   (the positive terms 0 after a non-finite step). ``PendubotTrack-v0`` is
   ``c_n = 1, c_w = c_p = 0``; ``PendubotTrack-v1`` the weights of
   :data:`pendubot_env.config.V1_REWARD`;
5. the episode terminates when ``|q2| >= q2_bound`` (code 1) or ``|q1 - pi/2| >= q1_bound``
   (code 2), and is truncated, if it did not terminate, once ``k >= max_episode_steps``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from pendubot_env.config import HALF_PI, Q1_OBS_HIGH, Q1_OBS_LOW, VELOCITY_BOUND, TaskConfig
from pendubot_env.model import accel_core
from pendubot_env.params import ExosystemParams, PendubotParams

__all__ = [
    "TERMINATION_REASONS",
    "StepResult",
    "TaskState",
    "exosystem",
    "initial",
    "integrate",
    "observation",
    "reward_terms",
    "step",
    "termination",
]

FloatArray = NDArray[np.float64]

#: ``info["termination_reason"]`` for each termination code.
TERMINATION_REASONS = ("", "q2_bound", "q1_bound", "non_finite")


class TaskState(NamedTuple):
    """The task's state: plant ``x`` (..., 4), exosystem start ``w0`` (..., 2), step ``k`` (...)."""

    x: FloatArray
    w0: FloatArray
    k: NDArray[np.int64]


class StepResult(NamedTuple):
    """What :func:`step` returns (``code`` indexes :data:`TERMINATION_REASONS`)."""

    state: TaskState
    observation: NDArray[np.float32]
    reward: FloatArray
    terms: dict[str, FloatArray]
    code: NDArray[np.int64]
    truncated: NDArray[np.bool_]
    torque: FloatArray


def initial(u: Any, config: TaskConfig, exo: ExosystemParams) -> TaskState:
    """The random start from five uniforms ``u`` (..., 5) in [0, 1) (``np_random.random(5)``).

    ``q1 = pi/2 + a (2 u0 - 1)``, ``q2 = a (2 u1 - 1)``, ``dq_i = v (2 u_{i+1} - 1)`` and
    ``w(0) = A (sin phi, cos phi)`` with ``phi = lo + (hi - lo) u4``.
    """
    u = np.asarray(u, dtype=np.float64)
    a, v = config.init_angle_range, config.init_velocity_range
    lo, hi = config.phase_range
    phase = lo + (hi - lo) * u[..., 4]
    x = np.stack(
        [HALF_PI + a * (2 * u[..., 0] - 1), a * (2 * u[..., 1] - 1),
         v * (2 * u[..., 2] - 1), v * (2 * u[..., 3] - 1)], axis=-1,
    )  # fmt: skip
    w0 = exo.amplitude * np.stack([np.sin(phase), np.cos(phase)], axis=-1)
    return TaskState(x, w0, np.zeros(u.shape[:-1], dtype=np.int64))


def exosystem(state: TaskState, config: TaskConfig, exo: ExosystemParams) -> FloatArray:
    """``w(k dt) = [[cos, sin], [-sin, cos]](alpha k dt) w(0)``: the exact solution of
    ``dw/dt = S w`` (the paper's exosystem, eq. (4)). Returns shape (..., 2)."""
    t = exo.alpha * state.k * config.dt
    st, ct = np.sin(t), np.cos(t)
    w01, w02 = state.w0[..., 0], state.w0[..., 1]
    return np.stack([ct * w01 + st * w02, -st * w01 + ct * w02], axis=-1)


def _derivative(x: FloatArray, tau: FloatArray, params: PendubotParams) -> FloatArray:
    q1, q2, dq1, dq2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    ddq1, ddq2 = accel_core(
        np.cos(q1), np.cos(q1 + q2), np.sin(q2), np.cos(q2), dq1, dq2, tau, params.coefficients
    )
    return np.stack([dq1, dq2, ddq1, ddq2], axis=-1)


def integrate(x: Any, tau: Any, config: TaskConfig, params: PendubotParams) -> FloatArray:
    """``substeps`` classical RK4 steps of size ``dt / substeps``, torque ``tau`` held."""
    x = np.asarray(x, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    h = config.substep
    with np.errstate(all="ignore"):  # a blow-up is detected by the caller
        for _ in range(config.substeps):
            k1 = _derivative(x, tau, params)
            k2 = _derivative(x + 0.5 * h * k1, tau, params)
            k3 = _derivative(x + 0.5 * h * k2, tau, params)
            k4 = _derivative(x + h * k3, tau, params)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def observation(state: TaskState, config: TaskConfig, exo: ExosystemParams) -> NDArray[np.float32]:
    """``(q1, q2, dq1, dq2, w1, w2)`` as float32, the plant part clipped to the bounds of
    the observation space (``q1`` to pi/2 -+ pi, ``q2`` to -+pi, velocities to -+40 rad/s)."""
    x = state.x
    vb = VELOCITY_BOUND
    plant = np.stack(
        [np.clip(x[..., 0], Q1_OBS_LOW, Q1_OBS_HIGH), np.clip(x[..., 1], -np.pi, np.pi),
         np.clip(x[..., 2], -vb, vb), np.clip(x[..., 3], -vb, vb)], axis=-1,
    )  # fmt: skip
    return np.concatenate([plant, exosystem(state, config, exo)], axis=-1).astype(np.float32)


def termination(x: FloatArray, finite: Any, config: TaskConfig) -> NDArray[np.int64]:
    """Code 1 for ``|q2| >= q2_bound``, else 2 for ``|q1 - pi/2| >= q1_bound``, 3 where the
    integration was not ``finite``, 0 while the episode runs."""
    code = np.where(np.abs(x[..., 0] - HALF_PI) >= config.q1_bound, 2, 0)
    code = np.where(np.abs(x[..., 1]) >= config.q2_bound, 1, code)
    return np.where(finite, code, 3).astype(np.int64)


def reward_terms(
    state: TaskState, action: Any, code: Any, config: TaskConfig, exo: ExosystemParams
) -> dict[str, FloatArray]:
    """The reward's terms after a step, each bounded (their sum is the reward).

    With ``e = q2 - w2``, ``p = q1 + q2 - pi/2`` and the clipped action ``a``:

    * ``tracking``: ``tracking_weight exp(-|e| / tracking_scale) g`` in [0, tracking_weight];
    * ``tracking_wide``: ``tracking_wide_weight exp(-|e| / tracking_wide_scale) g`` in
      [0, tracking_wide_weight];
    * ``posture``: ``posture_weight exp(-|p| / posture_scale)`` in [0, posture_weight]
      (link 2 vertical);
    * ``torque``: ``-torque_weight a^2`` in [-torque_weight, 0];

    where the gate ``g`` is the posture kernel ``exp(-|p| / posture_scale)`` with
    ``posture_gate`` (v2), else 1. The three positive terms are 0 after a non-finite step
    (code 3).
    """
    x = state.x
    e = x[..., 1] - exosystem(state, config, exo)[..., 1]
    p = x[..., 0] + x[..., 1] - HALF_PI
    bad = np.asarray(code) == 3
    c = config
    with np.errstate(all="ignore"):  # a non-finite step is masked below
        kp = np.exp(-np.abs(p) / c.posture_scale)
        gate = kp if c.posture_gate else 1.0
        narrow = c.tracking_weight * np.exp(-np.abs(e) / c.tracking_scale) * gate
        wide = c.tracking_wide_weight * np.exp(-np.abs(e) / c.tracking_wide_scale) * gate
        posture = c.posture_weight * kp
    a = np.asarray(action, dtype=np.float64)
    return {
        "tracking": np.where(bad, 0.0, narrow),
        "tracking_wide": np.where(bad, 0.0, wide),
        "posture": np.where(bad, 0.0, posture),
        "torque": -c.torque_weight * a * a,
    }


def step(
    state: TaskState,
    action: Any,
    config: TaskConfig,
    params: PendubotParams,
    exo: ExosystemParams,
) -> StepResult:
    """One control period from ``state`` under ``action`` (..., finite, unclipped)."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    tau = params.tau_max * a
    y = integrate(state.x, tau, config, params)
    finite = np.all(np.isfinite(y), axis=-1)
    x = np.where(finite[..., None], y, state.x)
    new = TaskState(x, state.w0, state.k + 1)
    code = termination(x, finite, config)
    terms = reward_terms(new, a, code, config, exo)
    truncated = (code == 0) & (new.k >= config.max_episode_steps)
    # in this order, the kernel's: with the v0 weights, 0.0 is added twice, exactly
    reward = ((terms["tracking"] + terms["tracking_wide"]) + terms["posture"]) + terms["torque"]
    return StepResult(new, observation(new, config, exo), reward, terms, code, truncated, tau)
