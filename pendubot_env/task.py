"""The tracking task's per-step logic, written once for the single and the batched env.

Reward, termination, observation clipping, the exosystem's closed-form propagation and the
mapping of uniform draws to an initial state are plain scalar arithmetic compiled with numba.
:class:`pendubot_env.env.PendubotTrackEnv` calls :func:`task_step` once per step; the vector
environment calls :func:`task_batch_step`, which runs the batched RK4 kernel and then the
very same scalar functions on every row, so both paths agree bit for bit.

No gymnasium and no random numbers here: the envs draw the uniforms and pass them in.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from pendubot_env.integrators import rk4_kernel, rk4_soa_kernel

__all__ = [
    "TERMINATION_REASONS",
    "VELOCITY_BOUND",
    "clip_observation",
    "initial_state",
    "task_batch_reset",
    "task_batch_step",
    "task_finish",
    "task_step",
]

HALF_PI = 0.5 * math.pi
#: Observation clip bounds for the joint velocities, rad/s.
VELOCITY_BOUND = 40.0
# float32-representable bounds of q1 in the observation (pi/2 -+ pi rounded to float32)
_Q1_LO = float(np.float32(HALF_PI - math.pi))
_Q1_HI = float(np.float32(HALF_PI + math.pi))

#: ``info["termination_reason"]`` for each termination code returned by the kernels.
TERMINATION_REASONS = ("", "q2_bound", "q1_bound", "non_finite")


@numba.njit(cache=True, inline="always")
def clip_observation(
    q1: float, q2: float, dq1: float, dq2: float
) -> tuple[float, float, float, float]:
    """The plant part of the observation: the state clipped to the observation bounds."""
    vb = VELOCITY_BOUND
    return (
        min(max(q1, _Q1_LO), _Q1_HI),
        min(max(q2, -math.pi), math.pi),
        min(max(dq1, -vb), vb),
        min(max(dq2, -vb), vb),
    )


@numba.njit(cache=True)
def initial_state(
    u0: float,
    u1: float,
    u2: float,
    u3: float,
    u4: float,
    angle_range: float,
    velocity_range: float,
    phase_lo: float,
    phase_hi: float,
    amplitude: float,
) -> tuple[float, float, float, float, float, float]:
    """Random starting state from five uniforms in [0, 1) (the env's "Starting State").

    Returns ``(q1, q2, dq1, dq2, w1, w2)``: ``q1 = pi/2 + a (2 u0 - 1)``,
    ``q2 = a (2 u1 - 1)``, ``dq_i = v (2 u_{i+1} - 1)``, ``w = A (sin phi, cos phi)`` with
    ``phi = lo + (hi - lo) u4``.
    """
    a, v = angle_range, velocity_range
    phase = phase_lo + (phase_hi - phase_lo) * u4
    return (
        HALF_PI + a * (2.0 * u0 - 1.0),
        a * (2.0 * u1 - 1.0),
        v * (2.0 * u2 - 1.0),
        v * (2.0 * u3 - 1.0),
        amplitude * math.sin(phase),
        amplitude * math.cos(phase),
    )


@numba.njit(cache=True, inline="always")
def task_finish(
    q1: float,
    q2: float,
    dq1: float,
    dq2: float,
    y1: float,
    y2: float,
    y3: float,
    y4: float,
    w01: float,
    w02: float,
    k: int,
    a: float,
    alpha: float,
    dt: float,
    tracking_scale: float,
    torque_weight: float,
    q1_bound: float,
    q2_bound: float,
    max_steps: int,
) -> tuple[float, float, float, float, float, float, float, float, float, int, bool]:
    """Everything after the integration of one control period.

    Parameters
    ----------
    q1, q2, dq1, dq2 : float
        State before the step.
    y1, y2, y3, y4 : float
        State after the RK4 integration.
    w01, w02 : float
        Exosystem state at the start of the episode.
    k : int
        Step count after this step (>= 1).
    a : float
        Clipped action in [-1, 1].

    Returns
    -------
    tuple
        ``(q1, q2, dq1, dq2, w1, w2, e, r_track, r_torque, code, truncated)``: the new state
        (the previous one if the integration was not finite), the exosystem at ``k dt``,
        the tracking error, the two reward terms, the termination code (an index into
        :data:`TERMINATION_REASONS`) and the truncation flag.
    """
    at = alpha * k * dt
    ct, st = math.cos(at), math.sin(at)
    w1 = ct * w01 + st * w02
    w2 = -st * w01 + ct * w02
    code = 0
    if not math.isfinite(y1 + y2 + y3 + y4):
        code = 3  # keep the last finite state for the observation
    else:
        q1, q2, dq1, dq2 = y1, y2, y3, y4
        if abs(q2) >= q2_bound:
            code = 1
        elif abs(q1 - HALF_PI) >= q1_bound:
            code = 2
    e = q2 - w2
    r_track = 0.0 if code == 3 else math.exp(-abs(e) / tracking_scale)
    r_torque = -torque_weight * a * a
    truncated = code == 0 and k >= max_steps
    return q1, q2, dq1, dq2, w1, w2, e, r_track, r_torque, code, truncated


@numba.njit(cache=True)
def task_step(
    q1: float,
    q2: float,
    dq1: float,
    dq2: float,
    w01: float,
    w02: float,
    k: int,
    a: float,
    tau_max: float,
    h: float,
    n: int,
    coeffs: tuple[float, ...],
    alpha: float,
    dt: float,
    tracking_scale: float,
    torque_weight: float,
    q1_bound: float,
    q2_bound: float,
    max_steps: int,
) -> tuple[float, float, float, float, float, float, float, float, float, int, bool]:
    """One env step of a single Pendubot: clip the action, integrate, :func:`task_finish`.

    ``k`` is the step count *before* the step; ``a`` the finite, unclipped action (the
    applied torque is ``tau_max * clip(a, -1, 1)``). Returns what :func:`task_finish`
    returns.
    """
    a = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)
    y1, y2, y3, y4 = rk4_kernel(q1, q2, dq1, dq2, tau_max * a, h, n, coeffs)
    return task_finish(
        q1, q2, dq1, dq2, y1, y2, y3, y4, w01, w02, k + 1, a,
        alpha, dt, tracking_scale, torque_weight, q1_bound, q2_bound, max_steps,
    )  # fmt: skip


@numba.njit(cache=True)
def task_batch_reset(
    rows: NDArray[np.int64],
    u: NDArray[np.float64],
    x: NDArray[np.float64],
    w0: NDArray[np.float64],
    angle_range: float,
    velocity_range: float,
    phase_lo: float,
    phase_hi: float,
    amplitude: float,
) -> None:
    """In place: ``x[:, rows]`` and ``w0[:, rows]`` from the uniforms ``u`` (len(rows), 5).

    ``x`` has shape (4, N) (structure of arrays), ``w0`` shape (2, N).
    """
    for j in range(rows.shape[0]):
        i = rows[j]
        s = initial_state(
            u[j, 0], u[j, 1], u[j, 2], u[j, 3], u[j, 4],
            angle_range, velocity_range, phase_lo, phase_hi, amplitude,
        )  # fmt: skip
        x[0, i], x[1, i], x[2, i], x[3, i] = s[0], s[1], s[2], s[3]
        w0[0, i], w0[1, i] = s[4], s[5]


@numba.njit(cache=True, error_model="numpy")
def task_batch_step(
    x: NDArray[np.float64],
    w0: NDArray[np.float64],
    w: NDArray[np.float64],
    k: NDArray[np.int64],
    action: NDArray[np.float64],
    resetting: NDArray[np.bool_],
    y: NDArray[np.float64],
    tau: NDArray[np.float64],
    obs: NDArray[np.float32],
    reward: NDArray[np.float64],
    terms: NDArray[np.float64],
    code: NDArray[np.int8],
    truncated: NDArray[np.bool_],
    tau_max: float,
    h: float,
    n: int,
    coeffs: tuple[float, ...],
    alpha: float,
    dt: float,
    tracking_scale: float,
    torque_weight: float,
    q1_bound: float,
    q2_bound: float,
    max_steps: int,
) -> None:
    """In place: one env step of every row, :func:`task_step` row by row.

    Rows with ``resetting[i]`` were just reset by the caller (``x``, ``w0`` hold the new
    episode's start): they are not stepped, their step count is set to 0 and their outputs
    are those of ``reset`` (reward 0, not done).

    Parameters
    ----------
    x : ndarray, shape (4, N)
        Plant states (rows ``q1, q2, dq1, dq2``), updated.
    w0, w : ndarray, shape (2, N)
        Exosystem state at the start of the episode, and now (updated).
    k : ndarray of int64, shape (N,)
        Step counts, updated.
    action : ndarray, shape (N,)
        Finite, unclipped actions.
    resetting : ndarray of bool, shape (N,)
    y : ndarray, shape (4, N)
        Work space.
    tau, reward : ndarray, shape (N,)
        Out: applied torque (N m) and reward.
    obs : ndarray of float32, shape (N, 6)
        Out: observations.
    terms : ndarray, shape (3, N)
        Out: tracking error, tracking reward, torque reward.
    code : ndarray of int8, shape (N,)
        Out: termination code (index into :data:`TERMINATION_REASONS`).
    truncated : ndarray of bool, shape (N,)
        Out.
    """
    m = x.shape[1]
    for i in range(m):
        a = action[i]
        a = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)
        action[i] = a
        tau[i] = 0.0 if resetting[i] else tau_max * a
        y[0, i], y[1, i], y[2, i], y[3, i] = x[0, i], x[1, i], x[2, i], x[3, i]
    rk4_soa_kernel(y[0], y[1], y[2], y[3], tau, h, n, coeffs)
    for i in range(m):
        if resetting[i]:
            k[i] = 0
            w[0, i], w[1, i] = w0[0, i], w0[1, i]
            e = x[1, i] - w[1, i]
            rt, rq, c, tr = 0.0, 0.0, 0, False
        else:
            k[i] += 1
            s = task_finish(
                x[0, i], x[1, i], x[2, i], x[3, i], y[0, i], y[1, i], y[2, i], y[3, i],
                w0[0, i], w0[1, i], k[i], action[i],
                alpha, dt, tracking_scale, torque_weight, q1_bound, q2_bound, max_steps,
            )  # fmt: skip
            x[0, i], x[1, i], x[2, i], x[3, i] = s[0], s[1], s[2], s[3]
            w[0, i], w[1, i] = s[4], s[5]
            e, rt, rq, c, tr = s[6], s[7], s[8], s[9], s[10]
        o = clip_observation(x[0, i], x[1, i], x[2, i], x[3, i])
        obs[i, 0], obs[i, 1], obs[i, 2], obs[i, 3] = o[0], o[1], o[2], o[3]
        obs[i, 4], obs[i, 5] = w[0, i], w[1, i]
        reward[i] = rt + rq
        terms[0, i], terms[1, i], terms[2, i] = e, rt, rq
        code[i] = c
        truncated[i] = tr
