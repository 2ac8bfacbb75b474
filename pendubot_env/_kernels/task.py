"""The compiled tracking task: the one batched step that every fast path runs.

One step of :func:`pendubot_env.reference.step` for ``N`` rows is :func:`batch_integrate`
(the branch-free RK4 of every row under its torque), then, only for the rare rows whose
branch-free trigonometry left its range, :func:`batch_integrate_checked`, then
:func:`batch_finish` (termination, exosystem, reward terms, observation, outputs). Rows
flagged ``resetting`` (Gymnasium's next-step autoreset; their new start already in ``s``,
drawn by :mod:`pendubot_env.reference` from :func:`draw_uniforms`) get the outputs of a reset.
The single env runs the same functions on a batch of one, so a single env and row ``i`` of a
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
    REC_COEFFICIENTS,
    REC_DT,
    REC_MAX_EPISODE_STEPS,
    REC_POSTURE_GATE,
    REC_POSTURE_SCALE,
    REC_POSTURE_WEIGHT,
    REC_Q1_BOUND,
    REC_Q2_BOUND,
    REC_SUBSTEP,
    REC_SUBSTEPS,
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
    "draw_uniforms",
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
    alpha, sigma, lam = rec[REC_ALPHA], rec[REC_TRACKING_SCALE], rec[REC_TORQUE_WEIGHT]
    dt, q1b, q2b = rec[REC_DT], rec[REC_Q1_BOUND], rec[REC_Q2_BOUND]
    kmax = int(rec[REC_MAX_EPISODE_STEPS])
    c_track, c_wide = rec[REC_TRACKING_WEIGHT], rec[REC_TRACKING_WIDE_WEIGHT]
    c_post, gated = rec[REC_POSTURE_WEIGHT], rec[REC_POSTURE_GATE] != 0.0
    sigma_wide, sigma_post = rec[REC_TRACKING_WIDE_SCALE], rec[REC_POSTURE_SCALE]
    vb = VELOCITY_BOUND
    for i in range(s.shape[1]):
        rs = resetting[i]
        x = (s[0, i], s[1, i], s[2, i], s[3, i])
        z = (y[i, 0], y[i, 1], y[i, 2], y[i, 3])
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
        a = act[0, i]
        r_torque = 0.0 if rs else -lam * a * a
        s[0, i], s[1, i], s[2, i], s[3, i] = q
        k[i] = kk
        obs[i, 0] = min(max(q[0], Q1_OBS_LOW), Q1_OBS_HIGH)
        obs[i, 1] = min(max(q[1], -math.pi), math.pi)
        obs[i, 2] = min(max(q[2], -vb), vb)
        obs[i, 3] = min(max(q[3], -vb), vb)
        obs[i, 4], obs[i, 5] = w1, w2
        out[OUT_REWARD, i] = ((r_track + r_wide) + r_post) + r_torque
        out[OUT_TORQUE, i] = act[1, i]
        out[OUT_ERROR, i] = e
        out[OUT_R_TRACK, i] = r_track
        out[OUT_R_TORQUE, i] = r_torque
        out[OUT_R_WIDE, i] = r_wide
        out[OUT_R_POSTURE, i] = r_post
        out[OUT_W1, i], out[OUT_W2, i] = w1, w2
        out[OUT_TIME, i] = kk * dt
        out[OUT_CODE, i] = code
        out[OUT_TRUNCATED, i] = 1.0 if code == 0 and kk >= kmax and not rs else 0.0


@numba.njit(cache=True)
def draw_uniforms(rows: NDArray[np.int64], rng: NDArray[np.uint64]) -> NDArray[np.float64]:
    """Five uniforms for each row in ``rows`` (len(rows), 5), each from its own ``PCG64``
    state ``rng[i]``, exactly as that generator's ``random(5)``."""
    u = np.empty((rows.shape[0], 5))
    for j in range(rows.shape[0]):
        for c in range(5):
            u[j, c] = next_double(rng, rows[j])
    return u
