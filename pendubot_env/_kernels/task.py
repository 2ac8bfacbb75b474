"""The compiled tracking task: the one batched step that every fast path runs.

One step of :func:`pendubot_env.reference.step` for ``N`` rows is :func:`batch_integrate`
(the branch-free RK4 of every row under its torque), then, only for the rare rows whose
branch-free trigonometry left its range, :func:`batch_integrate_checked`, then
:func:`batch_finish` (termination, exosystem, reward terms, observation, outputs). Rows
flagged ``resetting`` (Gymnasium's next-step autoreset; their new start already in ``s``,
drawn by :func:`batch_start` from :func:`draw_uniforms`) get the outputs of a reset.
The single env's :func:`single_step` composes the same functions for one row into one call
(its reset: :func:`batch_start` and :func:`finish_row`), so a single env and row ``i`` of a
batch agree bit for bit (``README.md`` beside this file lists the invariants).

Layout: ``s`` (6, N) holds ``q1, q2, dq1, dq2, w1(0), w2(0)`` per column; ``k`` (N,) the step
counts; ``rec`` the record of :meth:`pendubot_env.config.TaskConfig.kernel_record`; ``out``
(``OUT_SIZE``, N) the step's outputs, one row per ``OUT_*`` constant.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from pendubot_env._kernels.fma import fma
from pendubot_env._kernels.pcg64 import next_double
from pendubot_env._kernels.trig import sincos, sincos_reduced, sincos_shift, sincos_shift_checked
from pendubot_env.config import (
    HALF_PI,
    Q1_OBS_HIGH,
    Q1_OBS_LOW,
    REC_ALPHA,
    REC_AMPLITUDE,
    REC_COEFFICIENTS,
    REC_DT,
    REC_INIT_ANGLE_RANGE,
    REC_INIT_VELOCITY_RANGE,
    REC_MAX_EPISODE_STEPS,
    REC_PHASE_RANGE,
    REC_POSTURE_GATE,
    REC_POSTURE_SCALE,
    REC_POSTURE_WEIGHT,
    REC_Q1_BOUND,
    REC_Q2_BOUND,
    REC_SUBSTEP,
    REC_SUBSTEPS,
    REC_TAU_MAX,
    REC_TORQUE_WEIGHT,
    REC_TRACKING_SCALE,
    REC_TRACKING_WEIGHT,
    REC_TRACKING_WIDE_SCALE,
    REC_TRACKING_WIDE_WEIGHT,
    VELOCITY_BOUND,
)
from pendubot_env.model import accel_core

__all__ = [
    "OUT_CODE",
    "OUT_ERROR",
    "OUT_INFO",
    "OUT_REWARD",
    "OUT_R_POSTURE",
    "OUT_R_TORQUE",
    "OUT_R_TRACK",
    "OUT_R_WIDE",
    "OUT_SIZE",
    "OUT_TIME",
    "OUT_TORQUE",
    "OUT_TRUNCATED",
    "OUT_W1",
    "OUT_W2",
    "batch_finish",
    "batch_integrate",
    "batch_integrate_checked",
    "batch_start",
    "draw_uniforms",
    "finish_row",
    "single_step",
    "single_step_checked",
]

# rows of ``out``
(
    OUT_REWARD,
    OUT_TORQUE,
    OUT_ERROR,
    OUT_R_TRACK,
    OUT_R_TORQUE,
    OUT_W1,
    OUT_W2,
    OUT_TIME,
    OUT_CODE,
    OUT_TRUNCATED,
    OUT_R_WIDE,
    OUT_R_POSTURE,
) = range(12)
OUT_SIZE = 12

#: The env's ``info`` keys that are rows of ``out``, in the order of ``info``. A new reward
#: term gets its ``OUT_*`` row above, its line in :func:`batch_finish` and its entry here.
OUT_INFO = {
    "reference": OUT_W2,
    "tracking_error": OUT_ERROR,
    "torque": OUT_TORQUE,
    "time": OUT_TIME,
    "reward_tracking": OUT_R_TRACK,
    "reward_torque": OUT_R_TORQUE,
    "reward_tracking_wide": OUT_R_WIDE,
    "reward_posture": OUT_R_POSTURE,
}


_accel = numba.njit(cache=True, forceinline=True)(accel_core)


def _make_substep(full: Any, shift: Any) -> Any:
    """One classical RK4 step of size ``h``, compiled around the trigonometry it is given.

    ``full(q)`` gives ``(sin q, cos q)`` at the substep's start; ``shift(s, c, q, d)`` those
    of the stage angle ``q + d`` from them by the addition theorems. The batched loop takes
    the branch-free pair (NaN outside their range, so that the row is recomputed), the
    recompute the checked pair; both give the same bits wherever the branch-free pair is
    finite. The dynamics are :func:`pendubot_env.model.accel_core`, with
    ``cos(q1 + q2) = c1 c2 - s1 s2``.
    """

    def substep(
        x: tuple[float, float, float, float], tau: float, h: float, coeffs: tuple[float, ...]
    ) -> tuple[float, float, float, float]:
        q1, q2, dq1, dq2 = x
        s1, c1 = full(q1)
        s2, c2 = full(q2)
        hh = 0.5 * h
        a1, b1 = _accel(c1, fma(c1, c2, -(s1 * s2)), s2, c2, dq1, dq2, tau, coeffs)
        # stage 2 at h/2 from stage 1's slopes
        u1, v1 = shift(s1, c1, q1, hh * dq1)
        u2, v2 = shift(s2, c2, q2, hh * dq2)
        p1, p2 = fma(hh, a1, dq1), fma(hh, b1, dq2)
        a2, b2 = _accel(v1, fma(v1, v2, -(u1 * u2)), u2, v2, p1, p2, tau, coeffs)
        # stage 3 at h/2 from stage 2's
        u1, v1 = shift(s1, c1, q1, hh * p1)
        u2, v2 = shift(s2, c2, q2, hh * p2)
        r1, r2 = fma(hh, a2, dq1), fma(hh, b2, dq2)
        a3, b3 = _accel(v1, fma(v1, v2, -(u1 * u2)), u2, v2, r1, r2, tau, coeffs)
        # stage 4 at h from stage 3's
        u1, v1 = shift(s1, c1, q1, h * r1)
        u2, v2 = shift(s2, c2, q2, h * r2)
        t1, t2 = fma(h, a3, dq1), fma(h, b3, dq2)
        a4, b4 = _accel(v1, fma(v1, v2, -(u1 * u2)), u2, v2, t1, t2, tau, coeffs)
        h6 = h / 6.0
        return (
            fma(h6, dq1 + 2.0 * (p1 + r1) + t1, q1),
            fma(h6, dq2 + 2.0 * (p2 + r2) + t2, q2),
            fma(h6, a1 + 2.0 * (a2 + a3) + a4, dq1),
            fma(h6, b1 + 2.0 * (b2 + b3) + b4, dq2),
        )

    return numba.njit(cache=True, forceinline=True)(substep)


_substep_fast = _make_substep(sincos_reduced, sincos_shift)
_substep_checked = _make_substep(sincos, sincos_shift_checked)


@numba.njit(cache=True, forceinline=True)
def _coeffs(rec: NDArray[np.float64]) -> tuple[float, ...]:
    c = REC_COEFFICIENTS
    return (
        rec[c], rec[c + 1], rec[c + 2], rec[c + 3], rec[c + 4],
        rec[c + 5], rec[c + 6], rec[c + 7], rec[c + 8],
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def batch_integrate(
    x: NDArray[np.float64], tau: NDArray[np.float64], rec: NDArray[np.float64]
) -> tuple[NDArray[np.float64], int]:
    """``substeps`` RK4 steps of the columns ``x[:4]`` (N) under the torques ``tau`` (N,), N m.

    Returns the states (N, 4) and the number of rows that are not finite: those whose
    branch-free trigonometry left its range in a stage (NaN), which
    :func:`batch_integrate_checked` computes again, or that overflowed. The substeps are the
    outer loop and the rows the inner one, which LLVM vectorises.
    """
    m = x.shape[1]
    h, n, coeffs = rec[REC_SUBSTEP], int(rec[REC_SUBSTEPS]), _coeffs(rec)
    y = np.empty((m, 4))  # one array written in the loop: no run-time overlap checks
    for i in range(m):
        y[i, 0], y[i, 1], y[i, 2], y[i, 3] = x[0, i], x[1, i], x[2, i], x[3, i]
    for _ in range(n):
        for i in range(m):
            y[i, 0], y[i, 1], y[i, 2], y[i, 3] = _substep_fast(
                (y[i, 0], y[i, 1], y[i, 2], y[i, 3]), tau[i], h, coeffs
            )
    bad = 0
    for i in range(m):
        bad += 0 if math.isfinite(y[i, 0] + y[i, 1] + y[i, 2] + y[i, 3]) else 1
    return y, bad


@numba.njit(cache=True, error_model="numpy")
def batch_integrate_checked(
    rows: NDArray[np.int64],
    x: NDArray[np.float64],
    tau: NDArray[np.float64],
    rec: NDArray[np.float64],
    y: NDArray[np.float64],
) -> None:
    """In place: the rows ``rows`` of :func:`batch_integrate`'s ``y`` computed again with the
    checked trigonometry (the C library beyond the polynomials' range)."""
    h, n, coeffs = rec[REC_SUBSTEP], int(rec[REC_SUBSTEPS]), _coeffs(rec)
    for j in range(rows.shape[0]):
        i = rows[j]
        z = (x[0, i], x[1, i], x[2, i], x[3, i])
        for _ in range(n):
            z = _substep_checked(z, tau[i], h, coeffs)
        y[i, 0], y[i, 1], y[i, 2], y[i, 3] = z


@numba.njit(cache=True, error_model="numpy")
def finish_row(
    s: NDArray[np.float64],
    k: NDArray[np.int64],
    rec: NDArray[np.float64],
    i: int,
    z: tuple[float, float, float, float],
    a: float,
    tau: float,
    rs: bool,
    obs: NDArray[np.float32],
    out: NDArray[np.float64],
) -> None:
    """Column ``i`` of :func:`batch_finish`: the integrated state ``z``, the clipped action
    ``a`` and the torque ``tau`` (N m) of the row; ``rs`` if it is resetting.

    Called, not inlined: :func:`batch_finish`, :func:`single_step`,
    :func:`single_step_checked` and the single env's reset (from Python) share one compiled
    copy, which keeps the cold start of ``gym.make`` to one compilation of it (a row's
    finish calls the C library's ``exp``, so inlining would not let a loop vectorise
    anyway)."""
    alpha, sigma, lam = rec[REC_ALPHA], rec[REC_TRACKING_SCALE], rec[REC_TORQUE_WEIGHT]
    dt, q1b, q2b = rec[REC_DT], rec[REC_Q1_BOUND], rec[REC_Q2_BOUND]
    kmax = int(rec[REC_MAX_EPISODE_STEPS])
    c_track, c_wide = rec[REC_TRACKING_WEIGHT], rec[REC_TRACKING_WIDE_WEIGHT]
    c_post, gated = rec[REC_POSTURE_WEIGHT], rec[REC_POSTURE_GATE] != 0.0
    sigma_wide, sigma_post = rec[REC_TRACKING_WIDE_SCALE], rec[REC_POSTURE_SCALE]
    vb = VELOCITY_BOUND
    x = (s[0, i], s[1, i], s[2, i], s[3, i])
    finite = math.isfinite(z[0] + z[1] + z[2] + z[3])
    q = x if rs or not finite else z
    code = 1 if abs(q[1]) >= q2b else (2 if abs(q[0] - HALF_PI) >= q1b else 0)
    code = 0 if rs else (code if finite else 3)
    kk = 0 if rs else k[i] + 1
    st, ct = sincos(alpha * kk * dt)
    w1 = fma(ct, s[4, i], st * s[5, i])
    w2 = fma(-st, s[4, i], ct * s[5, i])
    e = q[1] - w2
    off = rs or code == 3
    kp = math.exp(-abs(q[0] + q[1] - HALF_PI) / sigma_post)
    gate = kp if gated else 1.0  # v2's posture gate of the tracking terms
    r_track = 0.0 if off else c_track * math.exp(-abs(e) / sigma) * gate
    r_wide = 0.0 if off else c_wide * math.exp(-abs(e) / sigma_wide) * gate
    r_post = 0.0 if off else c_post * kp
    r_torque = 0.0 if rs else -lam * a * a
    s[0, i], s[1, i], s[2, i], s[3, i] = q
    k[i] = kk
    obs[i, 0] = min(max(q[0], Q1_OBS_LOW), Q1_OBS_HIGH)
    obs[i, 1] = min(max(q[1], -math.pi), math.pi)
    obs[i, 2] = min(max(q[2], -vb), vb)
    obs[i, 3] = min(max(q[3], -vb), vb)
    obs[i, 4], obs[i, 5] = w1, w2
    out[OUT_REWARD, i] = ((r_track + r_wide) + r_post) + r_torque
    out[OUT_TORQUE, i] = tau
    out[OUT_ERROR, i] = e
    out[OUT_R_TRACK, i] = r_track
    out[OUT_R_TORQUE, i] = r_torque
    out[OUT_R_WIDE, i] = r_wide
    out[OUT_R_POSTURE, i] = r_post
    out[OUT_W1, i], out[OUT_W2, i] = w1, w2
    out[OUT_TIME, i] = kk * dt
    out[OUT_CODE, i] = code
    out[OUT_TRUNCATED, i] = 1.0 if code == 0 and kk >= kmax and not rs else 0.0


@numba.njit(cache=True, error_model="numpy")
def batch_finish(
    s: NDArray[np.float64],
    k: NDArray[np.int64],
    rec: NDArray[np.float64],
    y: NDArray[np.float64],
    act: NDArray[np.float64],
    resetting: NDArray[np.bool_],
    obs: NDArray[np.float32],
    out: NDArray[np.float64],
) -> None:
    """In place: the rest of :func:`reference.step` after the integration, every column.

    ``y`` (N, 4) are the integrated states, ``act`` (2, N) the clipped actions and the
    torques. A non-finite integration keeps the state and ends the episode (code 3); a
    resetting row gets the outputs of a reset of the start in ``s``: step 0, torque and
    reward 0, not done. Writes the new ``s`` and ``k``, ``obs`` (N, 6) float32 and ``out``
    (``OUT_SIZE``, N).
    """
    for i in range(s.shape[1]):
        z = (y[i, 0], y[i, 1], y[i, 2], y[i, 3])
        finish_row(s, k, rec, i, z, act[0, i], act[1, i], resetting[i], obs, out)


@numba.njit(cache=True, forceinline=True)
def _values(s: NDArray[np.float64], out: NDArray[np.float64]) -> tuple[float, ...]:
    """``(q1, q2, dq1, dq2, out[0, 0], ..., out[OUT_SIZE - 1, 0])``."""
    return (
        s[0, 0], s[1, 0], s[2, 0], s[3, 0],
        out[0, 0], out[1, 0], out[2, 0], out[3, 0], out[4, 0], out[5, 0],
        out[6, 0], out[7, 0], out[8, 0], out[9, 0], out[10, 0], out[11, 0],
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def single_step(
    s: NDArray[np.float64],
    k: NDArray[np.int64],
    rec: NDArray[np.float64],
    action: float,
    obs: NDArray[np.float32],
    out: NDArray[np.float64],
) -> tuple[float, ...]:
    """One step of the single env (column 0 of ``s``, ``k``, ``out``) in one call.

    The same functions as :func:`batch_integrate` and :func:`batch_finish` for one row, so
    that it equals row ``i`` of a batch to the last bit: the action (finite) clipped to
    [-1, 1] and the torque ``tau_max a``, ``substeps`` RK4 steps with the branch-free
    trigonometry, then the finish. ``obs`` (6,) float32 gets the observation and ``out``
    (``OUT_SIZE``, 1) the outputs, in place; returns :func:`_values`.

    If the integration leaves the branch-free range (a NaN or an overflow), nothing is
    written and all values are NaN: the caller then calls :func:`single_step_checked`
    (the same step with the checked trigonometry, compiled on first need, as the batch's
    :func:`batch_integrate_checked`).
    """
    a = min(max(action, -1.0), 1.0)
    tau = a * rec[REC_TAU_MAX]
    h, n, coeffs = rec[REC_SUBSTEP], int(rec[REC_SUBSTEPS]), _coeffs(rec)
    z = (s[0, 0], s[1, 0], s[2, 0], s[3, 0])
    for _ in range(n):
        z = _substep_fast(z, tau, h, coeffs)
    if not math.isfinite(z[0] + z[1] + z[2] + z[3]):  # for single_step_checked
        return _NAN_VALUES
    finish_row(s, k, rec, 0, z, a, tau, False, obs.reshape((1, 6)), out)
    return _values(s, out)


_NAN_VALUES = (math.nan,) * 16


@numba.njit(cache=True, error_model="numpy")
def single_step_checked(
    s: NDArray[np.float64],
    k: NDArray[np.int64],
    rec: NDArray[np.float64],
    action: float,
    obs: NDArray[np.float32],
    out: NDArray[np.float64],
) -> tuple[float, ...]:
    """:func:`single_step` with the checked trigonometry, as :func:`batch_integrate_checked`,
    for the rare step that :func:`single_step` leaves undone (compiled on first need)."""
    a = min(max(action, -1.0), 1.0)
    tau = a * rec[REC_TAU_MAX]
    h, n, coeffs = rec[REC_SUBSTEP], int(rec[REC_SUBSTEPS]), _coeffs(rec)
    z = (s[0, 0], s[1, 0], s[2, 0], s[3, 0])
    for _ in range(n):
        z = _substep_checked(z, tau, h, coeffs)
    finish_row(s, k, rec, 0, z, a, tau, False, obs.reshape((1, 6)), out)
    return _values(s, out)


@numba.njit(cache=True, forceinline=True)
def _start_row(
    u: NDArray[np.float64], j: int, rec: NDArray[np.float64]
) -> tuple[float, float, float, float, float, float]:
    """:func:`pendubot_env.reference.initial` from the uniforms ``u[j]``: the start
    ``(q1, q2, dq1, dq2, w1(0), w2(0))``, with numpy's operations in numpy's order (the
    phase's sine and cosine from the C library, as ``np.sin`` and ``np.cos``)."""
    a, v = rec[REC_INIT_ANGLE_RANGE], rec[REC_INIT_VELOCITY_RANGE]
    lo, hi, amp = rec[REC_PHASE_RANGE], rec[REC_PHASE_RANGE + 1], rec[REC_AMPLITUDE]
    phase = lo + (hi - lo) * u[j, 4]
    return (
        HALF_PI + a * (2.0 * u[j, 0] - 1.0), a * (2.0 * u[j, 1] - 1.0),
        v * (2.0 * u[j, 2] - 1.0), v * (2.0 * u[j, 3] - 1.0),
        amp * math.sin(phase), amp * math.cos(phase),
    )  # fmt: skip


@numba.njit(cache=True)
def batch_start(
    rows: NDArray[np.int64],
    u: NDArray[np.float64],
    rec: NDArray[np.float64],
    s: NDArray[np.float64],
) -> None:
    """In place: the columns ``rows`` of ``s`` (6, N) get the starts drawn from the uniforms
    ``u`` (len(rows), 5) (:func:`pendubot_env.reference.initial`)."""
    for j in range(rows.shape[0]):
        i = rows[j]
        s[0, i], s[1, i], s[2, i], s[3, i], s[4, i], s[5, i] = _start_row(u, j, rec)


@numba.njit(cache=True)
def draw_uniforms(rows: NDArray[np.int64], rng: NDArray[np.uint64]) -> NDArray[np.float64]:
    """Five uniforms for each row in ``rows`` (len(rows), 5), each from its own ``PCG64``
    state ``rng[i]``, exactly as that generator's ``random(5)``."""
    u = np.empty((rows.shape[0], 5))
    for j in range(rows.shape[0]):
        for c in range(5):
            u[j, c] = next_double(rng, rows[j])
    return u
