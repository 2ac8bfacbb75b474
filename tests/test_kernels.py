"""The private kernel arithmetic (``pendubot_env._kernels``): fused multiply-add, branch-free
sine and cosine, the stage shift and the PCG64 draws.

Each is checked against an exact or independent reference (Fraction arithmetic, long double,
the C library, numpy's own Generator), with the error bound stated at the test.
"""

from __future__ import annotations

from fractions import Fraction

import numba
import numpy as np

from pendubot_env._kernels.fma import fma
from pendubot_env._kernels.pcg64 import load_states, next_double, store_states
from pendubot_env._kernels.trig import (
    SHIFT_MAX_ARG,
    SINCOS_MAX_ARG,
    sincos,
    sincos_reduced,
    sincos_shift,
    sincos_shift_checked,
)
from pendubot_env.batch import integrate
from pendubot_env.config import TaskConfig
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.reference import integrate as reference_integrate

LONG_DOUBLE_IS_WIDER = np.finfo(np.longdouble).nmant >= 63


@numba.njit
def _fma_batch(a, b, c, out):
    for i in range(a.shape[0]):
        out[i] = fma(a[i], b[i], c[i])


@numba.njit
def _shift_batch(q, d, s_out, c_out):
    for i in range(q.shape[0]):
        s, c = sincos_reduced(q[i])
        s_out[i], c_out[i] = sincos_shift(s, c, q[i], d[i])


def test_compiled_fma_rounds_once():
    """Against the exactly rounded a*b + c (Fraction arithmetic, then one rounding)."""
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-2, 2, (2, 2000))
    c = -a * b * (1 + rng.uniform(-1e-8, 1e-8, 2000))  # cancellation: where fusing matters
    got = np.empty(2000)
    _fma_batch(a, b, c, got)
    exact = [
        float(Fraction(x) * Fraction(y) + Fraction(z)) for x, y, z in zip(a, b, c, strict=True)
    ]
    np.testing.assert_array_equal(got, exact)
    assert not np.array_equal(got, a * b + c)  # the test can tell fused from unfused
    assert fma(np.float64(3.0), 2.0, 1.0) == 7.0  # Python: a * b + c


def test_shift_is_as_accurate_as_a_direct_sine_of_the_exact_angle():
    """Absolute error <= 2 * 2**-53 against sin/cos of the exact sum q + d (long double).

    Where ``long double`` is no wider than ``double``, the reference is numpy's sine of the
    rounded sum, whose own error is up to half an ulp of ``q``.
    """
    rng = np.random.default_rng(1)
    q = np.r_[rng.uniform(-10, 10, 50000), rng.uniform(-SINCOS_MAX_ARG, SINCOS_MAX_ARG, 50000)]
    d = rng.uniform(-SHIFT_MAX_ARG, SHIFT_MAX_ARG, q.size)
    s, c = np.empty_like(q), np.empty_like(q)
    _shift_batch(q, d, s, c)
    angle = q.astype(np.longdouble) + d.astype(np.longdouble)
    bound = 2 * 2.0**-53 + (0 if LONG_DOUBLE_IS_WIDER else 0.5 * np.spacing(np.abs(q)))
    for got, ref in ((s, np.sin(angle)), (c, np.cos(angle))):
        err = np.abs(got.astype(np.longdouble) - ref)
        assert np.all(err <= bound)


def test_shift_is_nan_outside_its_range_and_the_checked_one_falls_back():
    s, c = sincos_reduced(1.0)
    assert np.all(np.isnan(sincos_shift(s, c, 1.0, 1.01 * SHIFT_MAX_ARG)))
    assert np.all(np.isnan(sincos_shift(s, c, 1.0, np.nan)))
    assert sincos_shift_checked(s, c, 1.0, 0.5) == sincos(1.5)
    inside = sincos_shift_checked(s, c, 1.0, 0.1)
    assert inside == sincos_shift(s, c, 1.0, 0.1)
    np.testing.assert_allclose(inside, (np.sin(1.1), np.cos(1.1)), rtol=0, atol=3e-16)


@numba.njit
def _draws(states, i, out):
    for j in range(out.shape[0]):
        out[j] = next_double(states, i)


def test_reduced_sincos_matches_the_c_library_within_one_ulp():
    x = np.random.default_rng(0).uniform(-SINCOS_MAX_ARG, SINCOS_MAX_ARG, 20000)
    s, c = np.array([sincos_reduced(v) for v in x]).T
    assert np.max(np.abs(s - np.sin(x)) / np.spacing(np.abs(np.sin(x)))) <= 1.0
    assert np.max(np.abs(c - np.cos(x)) / np.spacing(np.abs(np.cos(x)))) <= 1.0
    assert np.all(np.isnan(sincos_reduced(2 * SINCOS_MAX_ARG)))
    assert sincos(1e7) == (np.sin(1e7), np.cos(1e7))  # the checked version falls back


def test_pcg64_kernel_draws_equal_numpy_generator():
    """The compiled PCG64 (128-bit LCG, i128 high product) reproduces Generator.random
    exactly across many states, and the states written back continue the generators."""
    gens = [np.random.default_rng(s) for s in range(20)]
    states = np.zeros((20, 4), dtype=np.uint64)
    load_states(gens, range(20), states)
    out = np.empty(257)
    for i in range(20):
        _draws(states, i, out)
        np.testing.assert_array_equal(out, np.random.default_rng(i).random(257))
    store_states(gens, range(20), states)
    for i, g in enumerate(gens):
        ref = np.random.default_rng(i)
        ref.random(257)
        assert g.bit_generator.state == ref.bit_generator.state


def test_fast_rows_leave_the_shift_range_and_are_recomputed():
    """|h/2 dq| > SHIFT_MAX_ARG makes the branch-free stage shift NaN: the row is computed
    again with the checked trigonometry. It must equal a batch of one of itself bit for bit
    (the single env's path) and the numpy reference within 1e-9 (a fast, large-torque row:
    rounding of ~500 operations at |dq| ~ 300 rad/s)."""
    h = 0.0025
    p = PendubotParams()
    rec = TaskConfig(dt=4 * h, substeps=4).kernel_record(p, ExosystemParams())
    x = np.array([[1.5, 0.1, 0.0, 0.0], [1.5, 0.1, 2.1 * SHIFT_MAX_ARG / h, -300.0]])
    tau = np.array([1.0, -1.0])
    both = integrate(np.ascontiguousarray(x.T), tau, rec)
    assert np.all(np.isfinite(both))
    for i in range(2):
        alone = integrate(np.ascontiguousarray(x[i : i + 1].T), tau[i : i + 1], rec)
        np.testing.assert_array_equal(alone[0], both[i])
        ref = reference_integrate(x[i], tau[i], TaskConfig(dt=4 * h, substeps=4), p)
        np.testing.assert_allclose(both[i], ref, rtol=1e-12, atol=1e-9)
