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
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from pendubot_env._exp import exp_inline
from pendubot_env._pcg64 import next_double
from pendubot_env._simd import NoAliasCompiler, fma, prefer_wide_vectors
from pendubot_env._trig import sincos
from pendubot_env.integrators import rk4_kernel, rk4_soa_kernel

__all__ = [
    "EXO_TABLE_MAX",
    "OUT_ERROR",
    "OUT_REFERENCE",
    "OUT_REWARD",
    "OUT_R_TORQUE",
    "OUT_R_TRACK",
    "OUT_TIME",
    "OUT_TORQUE",
    "TERMINATION_REASONS",
    "VELOCITY_BOUND",
    "clip_observation",
    "exo_table",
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
    sp, cp = sincos(phase)
    return (
        HALF_PI + a * (2.0 * u0 - 1.0),
        a * (2.0 * u1 - 1.0),
        v * (2.0 * u2 - 1.0),
        v * (2.0 * u3 - 1.0),
        amplitude * sp,
        amplitude * cp,
    )


@numba.njit(cache=True, inline="always")
def _integration_finite(y1: float, y2: float, y3: float, y4: float) -> bool:
    """Whether the integrated state can be kept (else code 3 and the last finite state)."""
    return math.isfinite(y1 + y2 + y3 + y4)


@numba.njit(cache=True, inline="always")
def _plant_outcome(
    q1: float,
    q2: float,
    dq1: float,
    dq2: float,
    y1: float,
    y2: float,
    y3: float,
    y4: float,
    q1_bound: float,
    q2_bound: float,
) -> tuple[float, float, float, float, int]:
    """The new state (the previous one if the integration is not finite) and the code."""
    finite = _integration_finite(y1, y2, y3, y4)
    n1, n2, n3, n4 = (y1, y2, y3, y4) if finite else (q1, q2, dq1, dq2)
    code = 1 if abs(n2) >= q2_bound else (2 if abs(n1 - HALF_PI) >= q1_bound else 0)
    return n1, n2, n3, n4, code if finite else 3


@numba.njit(cache=True, inline="always")
def _exo_outcome(
    q2: float, w01: float, w02: float, st: float, ct: float, code: int, tracking_scale: float
) -> tuple[float, float, float, float]:
    """Exosystem state from ``(sin, cos)(alpha t)``, the tracking error and its reward."""
    w1 = fma(ct, w01, st * w02)
    w2 = fma(-st, w01, ct * w02)
    e = q2 - w2
    r_track = exp_inline(-abs(e) / tracking_scale)  # before the select, which then vectorises
    return w1, w2, e, (0.0 if code == 3 else r_track)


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
    n1, n2, n3, n4, code = _plant_outcome(q1, q2, dq1, dq2, y1, y2, y3, y4, q1_bound, q2_bound)
    st, ct = sincos(alpha * k * dt)  # inline polynomial, within 1 ulp of the C library
    w1, w2, e, r_track = _exo_outcome(n2, w01, w02, st, ct, code, tracking_scale)
    r_torque = -torque_weight * a * a
    truncated = code == 0 and k >= max_steps
    return n1, n2, n3, n4, w1, w2, e, r_track, r_torque, code, truncated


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
    rng: NDArray[np.uint64],
    x: NDArray[np.float64],
    w0: NDArray[np.float64],
    angle_range: float,
    velocity_range: float,
    phase_lo: float,
    phase_hi: float,
    amplitude: float,
) -> None:
    """In place: new random starts ``x[:, rows]`` and ``w0[:, rows]``.

    Each row draws five uniforms from its own generator, whose ``PCG64`` state is row ``i``
    of ``rng`` (see :mod:`pendubot_env._pcg64`), exactly as the single env's
    ``np_random.random(5)``. ``x`` has shape (4, N) (structure of arrays), ``w0`` (2, N).
    """
    for j in range(rows.shape[0]):
        _reset_row(rows[j], rng, x, w0, angle_range, velocity_range, phase_lo, phase_hi, amplitude)


@numba.njit(cache=True, inline="always")
def _reset_row(
    i: int,
    rng: NDArray[np.uint64],
    x: NDArray[np.float64],
    w0: NDArray[np.float64],
    angle_range: float,
    velocity_range: float,
    phase_lo: float,
    phase_hi: float,
    amplitude: float,
) -> None:
    u0, u1, u2 = next_double(rng, i), next_double(rng, i), next_double(rng, i)
    u3, u4 = next_double(rng, i), next_double(rng, i)
    s = initial_state(
        u0, u1, u2, u3, u4, angle_range, velocity_range, phase_lo, phase_hi, amplitude
    )
    x[0, i], x[1, i], x[2, i], x[3, i] = s[0], s[1], s[2], s[3]
    w0[0, i], w0[1, i] = s[4], s[5]


#: Largest number of entries of an :func:`exo_table` (a sub-env's step count beyond it
#: takes the computed sine).
EXO_TABLE_MAX = 1 << 16


@numba.njit(cache=True)
def exo_table(alpha: float, dt: float, length: int) -> NDArray[np.float64]:
    """``(sin, cos)(alpha k dt)`` for ``k = 0 .. length - 1``, shape (2, length).

    The very values :func:`task_finish` computes (:func:`sincos` of the same expression):
    the batched step looks them up by step count instead of evaluating a sine per row.
    """
    table = np.empty((2, length))
    for j in range(length):
        table[0, j], table[1, j] = sincos(alpha * j * dt)
    return table


@numba.njit(cache=True, error_model="numpy", pipeline_class=NoAliasCompiler)
def _rows_finish(
    resetting: Any, k: Any, code: Any, x1: Any, x2: Any, x3: Any, x4: Any,
    y1: Any, y2: Any, y3: Any, y4: Any, w01: Any, w02: Any, tab_s: Any, tab_c: Any,
    action: Any, tau: Any, w1: Any, w2: Any, ob: Any, so: Any, eo: Any,
    o_rew: Any, o_tau: Any, o_err: Any, o_rt: Any, o_rq: Any, o_ref: Any, o_time: Any,
    terminated: Any, truncated: Any, tracking_scale: float, torque_weight: float,
    q1_bound: float, q2_bound: float, dt: float, max_steps: int,
) -> None:  # fmt: skip
    """Everything after the integration, row by row: :func:`task_finish` on every row.

    A resetting row keeps its new start, step count 0, code 0, and gets the outputs of a
    reset (torque and reward 0, not done). The sine and cosine of ``alpha k dt`` come from
    the table ``tab_s, tab_c`` (:func:`exo_table`); a row whose step count is past the
    table's end gets its last entry here and is fixed by the caller.

    Every array is one-dimensional (``ob``, ``so``, ``eo`` are the flattened observation,
    state and exosystem rows), and none overlaps another: the function is compiled with
    :class:`~pendubot_env._simd.NoAliasCompiler`, which lets LLVM vectorise this one loop
    over some thirty arrays (with run-time overlap checks it gives up past a handful).
    """
    prefer_wide_vectors()
    last = tab_s.shape[0] - 1
    for i in range(k.shape[0]):
        rs, ki = resetting[i], k[i]
        kk = 0 if rs else ki + 1
        j = kk if kk < last else last
        st, ct = tab_s[j], tab_c[j]
        q1, q2, dq1, dq2 = x1[i], x2[i], x3[i], x4[i]
        n1, n2, n3, n4, c = _plant_outcome(
            q1, q2, dq1, dq2, y1[i], y2[i], y3[i], y4[i], q1_bound, q2_bound
        )
        a1, a2 = w01[i], w02[i]
        v1, v2, e, rt = _exo_outcome(n2, a1, a2, st, ct, c, tracking_scale)
        # a resetting row: its start (drawn before the integration), as after a reset
        n1, n2, n3, n4 = (q1, q2, dq1, dq2) if rs else (n1, n2, n3, n4)
        c = 0 if rs else c
        v1 = a1 if rs else v1
        v2 = a2 if rs else v2
        e = n2 - a2 if rs else e
        rt = 0.0 if rs else rt
        a = action[i]
        rq = 0.0 if rs else -torque_weight * a * a
        x1[i], x2[i], x3[i], x4[i] = n1, n2, n3, n4
        k[i] = kk
        code[i] = c
        w1[i], w2[i] = v1, v2
        o = clip_observation(n1, n2, n3, n4)
        j6 = 6 * i
        ob[j6], ob[j6 + 1], ob[j6 + 2], ob[j6 + 3] = o[0], o[1], o[2], o[3]
        ob[j6 + 4], ob[j6 + 5] = v1, v2
        j4 = 4 * i
        so[j4], so[j4 + 1], so[j4 + 2], so[j4 + 3] = n1, n2, n3, n4
        eo[2 * i], eo[2 * i + 1] = v1, v2
        o_rew[i] = rt + rq
        o_err[i], o_rt[i], o_rq[i], o_ref[i] = e, rt, rq, v2
        o_tau[i] = tau[i]
        o_time[i] = kk * dt
        terminated[i] = c != 0
        truncated[i] = (c == 0) & (kk >= max_steps) & (not rs)


#: Rows of the ``out`` array of :func:`task_batch_step`.
OUT_REWARD, OUT_TORQUE, OUT_ERROR, OUT_R_TRACK, OUT_R_TORQUE, OUT_REFERENCE, OUT_TIME = range(7)


@numba.njit(cache=True, error_model="numpy")
def task_batch_step(
    x: NDArray[np.float64],
    w0: NDArray[np.float64],
    w: NDArray[np.float64],
    k: NDArray[np.int64],
    code: NDArray[np.int8],
    action: NDArray[np.float64],
    resetting: NDArray[np.bool_],
    rng: NDArray[np.uint64],
    work: NDArray[np.float64],
    obs: NDArray[np.float32],
    out: NDArray[np.float64],
    state_out: NDArray[np.float64],
    exo_out: NDArray[np.float64],
    flags: NDArray[np.bool_],
    exo_tab: NDArray[np.float64],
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
    angle_range: float,
    velocity_range: float,
    phase_lo: float,
    phase_hi: float,
    amplitude: float,
) -> None:
    """In place: one env step of every row (:func:`task_step` row by row), resets included.

    Rows with ``resetting[i]`` start a new episode instead (Gymnasium's next-step
    autoreset): five uniforms from the row's generator (as :func:`task_batch_reset`), step
    count 0 and the outputs of ``reset`` (torque and reward 0, not done). Every output of the
    step is written here, once, into arrays the caller hands out as they are.

    Parameters
    ----------
    x : ndarray, shape (4, N)
        Plant states (rows ``q1, q2, dq1, dq2``), updated.
    w0, w : ndarray, shape (2, N)
        Exosystem state at the start of each episode (updated on reset), and now (updated).
    k : ndarray of int64, shape (N,)
        Step counts, updated.
    code : ndarray of int8, shape (N,)
        Out: termination code (index into :data:`TERMINATION_REASONS`).
    action : ndarray, shape (N,)
        Finite, unclipped actions (clipped in place).
    resetting : ndarray of bool, shape (N,)
    rng : ndarray of uint64, shape (N, 4)
        The sub-envs' ``PCG64`` states, advanced by the resets.
    work : ndarray, shape (5, N)
        Work space (the integrated states and the torques).
    obs : ndarray of float32, shape (N, 6)
        Out: observations.
    out : ndarray, shape (7, N)
        Out: reward, torque (N m), tracking error, tracking reward, torque reward,
        reference ``w2`` and time (s), in the order of the ``OUT_*`` constants.
    state_out, exo_out : ndarray, shape (N, 4) and (N, 2)
        Out: ``x`` and ``w`` after the step, one row per sub-env.
    flags : ndarray of bool, shape (2, N)
        Out: terminated, truncated.
    exo_tab : ndarray, shape (2, L)
        :func:`exo_table` of ``alpha, dt`` (any length ``L >= 1``).
    """
    prefer_wide_vectors()
    m = x.shape[1]
    y, tau = work[:4], work[4]
    for i in range(m):
        if resetting[i]:
            _reset_row(i, rng, x, w0, angle_range, velocity_range, phase_lo, phase_hi, amplitude)
    for i in range(m):  # branch-free: vectorised
        a = action[i]
        a = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)
        action[i] = a
        tau[i] = 0.0 if resetting[i] else tau_max * a
    rk4_soa_kernel(x, tau, h, n, coeffs, y)
    kmax = 0
    for i in range(m):
        ki = k[i]
        kmax = ki if ki > kmax else kmax
    last = exo_tab.shape[1] - 1
    beyond = kmax + 1 > last  # some row may be past the table's end: fixed below
    # the rest in one loop that LLVM vectorises (see _rows_finish)
    _rows_finish(
        resetting, k, code, x[0], x[1], x[2], x[3], y[0], y[1], y[2], y[3], w0[0], w0[1],
        exo_tab[0], exo_tab[1], action, tau, w[0], w[1],
        obs.reshape(6 * m), state_out.reshape(4 * m), exo_out.reshape(2 * m),
        out[OUT_REWARD], out[OUT_TORQUE], out[OUT_ERROR], out[OUT_R_TRACK], out[OUT_R_TORQUE],
        out[OUT_REFERENCE], out[OUT_TIME], flags[0], flags[1],
        tracking_scale, torque_weight, q1_bound, q2_bound, dt, max_steps,
    )  # fmt: skip
    if beyond:  # the rows past the table's end: the sine computed
        for i in range(m):
            if not resetting[i] and k[i] > last:
                st, ct = sincos(alpha * k[i] * dt)
                w1, w2, e, rt = _exo_outcome(
                    x[1, i], w0[0, i], w0[1, i], st, ct, code[i], tracking_scale
                )
                w[0, i], w[1, i] = w1, w2
                obs[i, 4], obs[i, 5] = w1, w2
                exo_out[i, 0], exo_out[i, 1] = w1, w2
                out[OUT_REWARD, i] = rt + out[OUT_R_TORQUE, i]
                out[OUT_ERROR, i], out[OUT_R_TRACK, i], out[OUT_REFERENCE, i] = e, rt, w2
