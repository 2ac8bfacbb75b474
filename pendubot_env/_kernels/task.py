"""The compiled tracking task: one batched step that every fast path runs.

:func:`batch_step` is :func:`pendubot_env.reference.step` for ``N`` rows at once, with
Gymnasium's next-step autoreset for the rows flagged ``resetting``; :func:`batch_reset`
draws new starts. The single env runs them on a batch of one, so a single env and row ``i`` of
a batch agree bit for bit (see ``README.md`` beside this file for the invariants).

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

from pendubot_env._kernels.exp import exp_inline
from pendubot_env._kernels.fma import fma
from pendubot_env._kernels.pcg64 import next_double
from pendubot_env._kernels.trig import sincos, sincos_reduced, sincos_shift, sincos_shift_checked
from pendubot_env.config import (
    HALF_PI,
    REC_ALPHA,
    REC_AMPLITUDE,
    REC_ANGLE_RANGE,
    REC_COEFFS,
    REC_DT,
    REC_H,
    REC_MAX_STEPS,
    REC_PHASE_HI,
    REC_PHASE_LO,
    REC_Q1_BOUND,
    REC_Q2_BOUND,
    REC_SUBSTEPS,
    REC_TAU_MAX,
    REC_TORQUE_WEIGHT,
    REC_TRACKING_SCALE,
    REC_VELOCITY_RANGE,
    VELOCITY_BOUND,
)
from pendubot_env.model import accel_core

__all__ = [
    "OUT_CODE",
    "OUT_ERROR",
    "OUT_REWARD",
    "OUT_R_TORQUE",
    "OUT_R_TRACK",
    "OUT_SIZE",
    "OUT_TIME",
    "OUT_TORQUE",
    "OUT_TRUNCATED",
    "OUT_W1",
    "OUT_W2",
    "batch_observe",
    "batch_reset",
    "batch_start",
    "batch_step",
    "rk4_rows",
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
) = range(10)
OUT_SIZE = 10

_Q1_LO = float(np.float32(HALF_PI - math.pi))
_Q1_HI = float(np.float32(HALF_PI + math.pi))

_accel = numba.njit(cache=True, forceinline=True)(accel_core)


def _make_substep(full: Any, shift: Any) -> Any:
    """One classical RK4 step of size ``h``, compiled around the trigonometry it is given.

    ``full(q)`` gives ``(sin q, cos q)`` at the substep's start; ``shift(s, c, q, d)`` those
    of the stage angle ``q + d`` from them by the addition theorems. The batched loop takes
    the branch-free pair (NaN outside their range, so the row is recomputed), the recompute
    the checked pair; both give the same bits wherever the branch-free pair is finite.
    """

    def accel(
        s1: float, c1: float, s2: float, c2: float, dq1: float, dq2: float, tau: float,
        coeffs: tuple[float, ...],
    ) -> tuple[float, float]:  # fmt: skip
        return _accel(c1, fma(c1, c2, -(s1 * s2)), s2, c2, dq1, dq2, tau, coeffs)

    accel_jit = numba.njit(cache=True, forceinline=True)(accel)

    def substep(
        x: tuple[float, float, float, float], tau: float, h: float, coeffs: tuple[float, ...]
    ) -> tuple[float, float, float, float]:
        q1, q2, dq1, dq2 = x
        s1, c1 = full(q1)
        s2, c2 = full(q2)
        hh = 0.5 * h
        a1, b1 = accel_jit(s1, c1, s2, c2, dq1, dq2, tau, coeffs)
        # stage 2 at h/2 from stage 1's slopes
        u1, v1 = shift(s1, c1, q1, hh * dq1)
        u2, v2 = shift(s2, c2, q2, hh * dq2)
        p1, p2 = fma(hh, a1, dq1), fma(hh, b1, dq2)
        a2, b2 = accel_jit(u1, v1, u2, v2, p1, p2, tau, coeffs)
        # stage 3 at h/2 from stage 2's
        u1, v1 = shift(s1, c1, q1, hh * p1)
        u2, v2 = shift(s2, c2, q2, hh * p2)
        r1, r2 = fma(hh, a2, dq1), fma(hh, b2, dq2)
        a3, b3 = accel_jit(u1, v1, u2, v2, r1, r2, tau, coeffs)
        # stage 4 at h from stage 3's
        u1, v1 = shift(s1, c1, q1, h * r1)
        u2, v2 = shift(s2, c2, q2, h * r2)
        t1, t2 = fma(h, a3, dq1), fma(h, b3, dq2)
        a4, b4 = accel_jit(u1, v1, u2, v2, t1, t2, tau, coeffs)
        h6 = h / 6.0
        return (
            fma(h6, dq1 + 2.0 * (p1 + r1) + t1, q1),
            fma(h6, dq2 + 2.0 * (p2 + r2) + t2, q2),
            fma(h6, a1 + 2.0 * (a2 + a3) + a4, dq1),
            fma(h6, b1 + 2.0 * (b2 + b3) + b4, dq2),
        )

    return numba.njit(cache=True, forceinline=True)(substep)


@numba.njit(cache=True, forceinline=True)
def _shift_branch_free(s: float, c: float, q: float, d: float) -> tuple[float, float]:
    return sincos_shift(s, c, d)


_substep_fast = _make_substep(sincos_reduced, _shift_branch_free)
_substep_checked = _make_substep(sincos, sincos_shift_checked)


@numba.njit(cache=True, forceinline=True)
def _coeffs(rec: NDArray[np.float64]) -> tuple[float, ...]:
    c = REC_COEFFS
    return (
        rec[c], rec[c + 1], rec[c + 2], rec[c + 3], rec[c + 4],
        rec[c + 5], rec[c + 6], rec[c + 7], rec[c + 8],
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def rk4_rows(
    x: NDArray[np.float64], tau: NDArray[np.float64], rec: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``substeps`` RK4 steps of every column of ``x`` (4, N) under ``tau`` (N,): a new array.

    The substeps are the outer loop and the rows the inner one, which LLVM vectorises. A row
    whose branch-free trigonometry left its range (NaN), or that overflowed, is recomputed
    with the checked trigonometry, which gives the same bits wherever both are defined.
    """
    m = x.shape[1]
    h, n, coeffs = rec[REC_H], int(rec[REC_SUBSTEPS]), _coeffs(rec)
    # one array of rows (q1, q2, dq1, dq2): a single array written, so that the vectorised
    # loop needs no run-time overlap checks between arrays
    y = np.empty((m, 4))
    for i in range(m):
        y[i, 0], y[i, 1], y[i, 2], y[i, 3] = x[0, i], x[1, i], x[2, i], x[3, i]
    for _ in range(n):
        for i in range(m):
            z = _substep_fast((y[i, 0], y[i, 1], y[i, 2], y[i, 3]), tau[i], h, coeffs)
            y[i, 0], y[i, 1], y[i, 2], y[i, 3] = z
    for i in range(m):
        if not math.isfinite(y[i, 0] + y[i, 1] + y[i, 2] + y[i, 3]):
            z = (x[0, i], x[1, i], x[2, i], x[3, i])
            for _ in range(n):
                z = _substep_checked(z, tau[i], h, coeffs)
            y[i, 0], y[i, 1], y[i, 2], y[i, 3] = z
    return y


@numba.njit(cache=True, forceinline=True)
def _start(
    s: NDArray[np.float64], i: int, u: tuple[float, float, float, float, float], rec: Any
) -> None:
    # reference.initial from five uniforms
    a, v = rec[REC_ANGLE_RANGE], rec[REC_VELOCITY_RANGE]
    lo, hi = rec[REC_PHASE_LO], rec[REC_PHASE_HI]
    sp, cp = sincos(lo + (hi - lo) * u[4])
    amp = rec[REC_AMPLITUDE]
    s[0, i] = HALF_PI + a * (2.0 * u[0] - 1.0)
    s[1, i] = a * (2.0 * u[1] - 1.0)
    s[2, i] = v * (2.0 * u[2] - 1.0)
    s[3, i] = v * (2.0 * u[3] - 1.0)
    s[4, i] = amp * sp
    s[5, i] = amp * cp


@numba.njit(cache=True, forceinline=True)
def _draw(rng: NDArray[np.uint64], i: int) -> tuple[float, float, float, float, float]:
    # five uniforms of row i's generator, as Generator.random(5)
    u0, u1, u2 = next_double(rng, i), next_double(rng, i), next_double(rng, i)
    return u0, u1, u2, next_double(rng, i), next_double(rng, i)


@numba.njit(cache=True)
def batch_start(
    rows: NDArray[np.int64], s: NDArray[np.float64], u: NDArray[np.float64], rec: Any
) -> None:
    """In place: the start of :func:`reference.initial` from the uniforms ``u`` (len(rows), 5)
    in the columns ``rows`` of ``s``."""
    for j in range(rows.shape[0]):
        _start(s, rows[j], (u[j, 0], u[j, 1], u[j, 2], u[j, 3], u[j, 4]), rec)


@numba.njit(cache=True)
def batch_reset(
    rows: NDArray[np.int64], s: NDArray[np.float64], rng: NDArray[np.uint64], rec: Any
) -> None:
    """In place: a random start in the columns ``rows`` of ``s``, from the generators.

    Row ``i`` draws five uniforms from the ``PCG64`` state ``rng[i]``, exactly as
    ``Generator.random(5)`` (see :mod:`pendubot_env._kernels.pcg64`).
    """
    for j in range(rows.shape[0]):
        i = rows[j]
        _start(s, i, _draw(rng, i), rec)


@numba.njit(cache=True, forceinline=True)
def _observe(
    obs: NDArray[np.float32], i: int, x: tuple[float, float, float, float], w1: float, w2: float
) -> None:
    vb = VELOCITY_BOUND
    obs[i, 0] = min(max(x[0], _Q1_LO), _Q1_HI)
    obs[i, 1] = min(max(x[1], -math.pi), math.pi)
    obs[i, 2] = min(max(x[2], -vb), vb)
    obs[i, 3] = min(max(x[3], -vb), vb)
    obs[i, 4] = w1
    obs[i, 5] = w2


@numba.njit(cache=True, error_model="numpy")
def batch_observe(
    rows: NDArray[np.int64],
    s: NDArray[np.float64],
    k: NDArray[np.int64],
    rec: Any,
    obs: NDArray[np.float32],
    out: NDArray[np.float64],
) -> None:
    """The observation and the outputs of a reset (reward 0, not done) of the columns
    ``rows`` as they are: what ``reset`` returns."""
    alpha, dt = rec[REC_ALPHA], rec[REC_DT]
    for j in range(rows.shape[0]):
        i = rows[j]
        st, ct = sincos(alpha * k[i] * dt)
        w1 = fma(ct, s[4, i], st * s[5, i])
        w2 = fma(-st, s[4, i], ct * s[5, i])
        _observe(obs, i, (s[0, i], s[1, i], s[2, i], s[3, i]), w1, w2)
        for r in range(out.shape[0]):
            out[r, i] = 0.0
        out[OUT_ERROR, i] = s[1, i] - w2
        out[OUT_W1, i], out[OUT_W2, i] = w1, w2
        out[OUT_TIME, i] = k[i] * dt


@numba.njit(cache=True, error_model="numpy")
def batch_step(
    s: NDArray[np.float64],
    k: NDArray[np.int64],
    rng: NDArray[np.uint64],
    rec: NDArray[np.float64],
    action: NDArray[np.float64],
    resetting: NDArray[np.bool_],
    obs: NDArray[np.float32],
    out: NDArray[np.float64],
) -> None:
    """In place: :func:`reference.step` of every column, or a new start where ``resetting``.

    A resetting row draws its start (:func:`batch_reset`), ignores its action and gets the
    outputs of a reset: step count 0, torque and reward 0, not done. ``action`` (N,) holds
    finite, unclipped actions; ``obs`` (N, 6) float32 and ``out`` (``OUT_SIZE``, N) are
    written for every row.
    """
    m = s.shape[1]
    tau_max, alpha, dt = rec[REC_TAU_MAX], rec[REC_ALPHA], rec[REC_DT]
    sigma, lam = rec[REC_TRACKING_SCALE], rec[REC_TORQUE_WEIGHT]
    q1b, q2b, kmax = rec[REC_Q1_BOUND], rec[REC_Q2_BOUND], int(rec[REC_MAX_STEPS])
    for i in range(m):
        if resetting[i]:
            _start(s, i, _draw(rng, i), rec)
    a = np.empty(m)
    tau = np.empty(m)
    for i in range(m):
        ai = min(max(action[i], -1.0), 1.0)
        a[i] = ai
        tau[i] = 0.0 if resetting[i] else tau_max * ai
    y = rk4_rows(s, tau, rec)
    # (sin, cos) of the exosystem's phase alpha k dt after the step, branch-free; a phase
    # beyond the branch-free range (NaN) is evaluated again with the checked sincos
    ph = np.empty((m, 2))
    for i in range(m):
        kk = 0 if resetting[i] else k[i] + 1
        ph[i, 0], ph[i, 1] = sincos_reduced(alpha * kk * dt)
    for i in range(m):
        if not math.isfinite(ph[i, 0]):
            kk = 0 if resetting[i] else k[i] + 1
            ph[i, 0], ph[i, 1] = sincos(alpha * kk * dt)
    for i in range(m):
        rs = resetting[i]
        x = (s[0, i], s[1, i], s[2, i], s[3, i])
        z = (y[i, 0], y[i, 1], y[i, 2], y[i, 3])
        finite = math.isfinite(z[0] + z[1] + z[2] + z[3])
        n = x if rs or not finite else z
        c = 1 if abs(n[1]) >= q2b else (2 if abs(n[0] - HALF_PI) >= q1b else 0)
        c = 0 if rs else (c if finite else 3)
        kk = 0 if rs else k[i] + 1
        st, ct = ph[i, 0], ph[i, 1]
        w1 = fma(ct, s[4, i], st * s[5, i])
        w2 = fma(-st, s[4, i], ct * s[5, i])
        e = n[1] - w2
        r_track = exp_inline(-abs(e) / sigma)  # before the select, which then vectorises
        r_track = 0.0 if rs or c == 3 else r_track
        r_torque = 0.0 if rs else -lam * a[i] * a[i]
        s[0, i], s[1, i], s[2, i], s[3, i] = n
        k[i] = kk
        _observe(obs, i, n, w1, w2)
        out[OUT_REWARD, i] = r_track + r_torque
        out[OUT_TORQUE, i] = tau[i]
        out[OUT_ERROR, i] = e
        out[OUT_R_TRACK, i] = r_track
        out[OUT_R_TORQUE, i] = r_torque
        out[OUT_W1, i], out[OUT_W2, i] = w1, w2
        out[OUT_TIME, i] = kk * dt
        out[OUT_CODE, i] = c
        out[OUT_TRUNCATED, i] = 1.0 if c == 0 and kk >= kmax and not rs else 0.0
