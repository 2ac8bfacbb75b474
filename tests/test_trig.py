"""The inline arithmetic of the kernels: fused multiply-add, sine/cosine shift, exponential.

References are independent of the code under test: exact rational arithmetic for the fused
multiply-add, 80-bit ``long double`` numpy for the shifted sine and cosine, and the C
library (numpy) for the exponential.
"""

import os
from fractions import Fraction

import numba
import numpy as np
import pytest

from pendubot_env._exp import exp_inline
from pendubot_env._simd import (
    NoAliasCompiler,
    float_from_bits,
    fma,
    prefer_wide_vectors,
    wide_vectors_enabled,
)
from pendubot_env._trig import (
    SHIFT_MAX_ARG,
    SINCOS_MAX_ARG,
    sincos,
    sincos_reduced,
    sincos_shift,
    sincos_shift_checked,
)
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.integrators import rk4_kernel, rk4_soa_kernel
from pendubot_env.params import PendubotParams
from pendubot_env.vector import PendubotBatch

LONG_DOUBLE_IS_WIDER = np.finfo(np.longdouble).nmant >= 63


@numba.njit
def _fma_batch(a, b, c, out):
    for i in range(a.shape[0]):
        out[i] = fma(a[i], b[i], c[i])


@numba.njit
def _shift_batch(q, d, s_out, c_out):
    for i in range(q.shape[0]):
        s, c = sincos_reduced(q[i])
        s_out[i], c_out[i] = sincos_shift(s, c, d[i])


@numba.njit
def _exp_batch(x, out):
    for i in range(x.shape[0]):
        out[i] = exp_inline(x[i])


@numba.njit
def _bits(b):
    return float_from_bits(b)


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


def test_float_from_bits_builds_powers_of_two():
    for k in (-1022, -1, 0, 1, 1023):
        assert _bits((k + 1023) << 52) == 2.0**k
    assert _bits(0) == 0.0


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
    assert np.all(np.isnan(sincos_shift(s, c, 1.01 * SHIFT_MAX_ARG)))
    assert np.all(np.isnan(sincos_shift(s, c, np.nan)))
    assert sincos_shift_checked(s, c, 1.0, 0.5) == sincos(1.5)
    inside = sincos_shift_checked(s, c, 1.0, 0.1)
    assert inside == sincos_shift(s, c, 0.1)
    np.testing.assert_allclose(inside, (np.sin(1.1), np.cos(1.1)), rtol=0, atol=3e-16)


def test_carried_sines_over_a_control_period_stay_within_a_few_ulp():
    """rk4_kernel evaluates sin/cos of the angles once per control period and carries
    them through the substeps by the addition theorems (_carry): after three carries
    (the env's 4 substeps) they are within 4 * 2**-53 of the sine of the angle reached
    (long double; 1.8 * 2**-53 seen here, a fresh evaluation is within about 1); the
    checked carry falls back to a full evaluation beyond
    SHIFT_MAX_ARG, which the branch-free one marks NaN."""
    from pendubot_env.integrators import _carry, _carry_reduced

    rng = np.random.default_rng(5)
    q0 = rng.uniform(-10, 10, 3000)
    steps = rng.uniform(-SHIFT_MAX_ARG, SHIFT_MAX_ARG, (3, q0.size))
    worst = 0.0
    for i in range(q0.size):
        q = q0[i]
        s, c = sincos(q)
        for d in steps[:, i]:
            q_next = q + d  # rounded, as the substep's new angle is
            s, c = _carry(s, c, q, q_next)
            q = q_next
        ref = np.longdouble(q)
        worst = max(worst, float(abs(s - np.sin(ref))), float(abs(c - np.cos(ref))))
    bound = 4 * 2.0**-53 if LONG_DOUBLE_IS_WIDER else 6 * 2.0**-53
    assert worst <= bound, worst
    s, c = sincos(1.0)
    assert _carry(s, c, 1.0, 1.5) == sincos(1.5)
    assert np.all(np.isnan(_carry_reduced(s, c, 1.0, 1.5)))
    assert _carry(s, c, 1.0, 1.1) == _carry_reduced(s, c, 1.0, 1.1)


def test_exp_inline_is_within_one_ulp_of_the_c_library():
    rng = np.random.default_rng(2)
    x = np.r_[
        rng.uniform(-745.2, 709.8, 100000),
        rng.uniform(-1, 1, 50000),
        rng.uniform(-745.2, -708, 50000),  # subnormal results
        [0.0, -0.0, 1e-300, -1e-300, 709.78, -745.13, -20.0, 20.0],
    ]
    got = np.empty_like(x)
    _exp_batch(x, got)
    ref = np.exp(x)
    positive = ref > 0
    assert np.max(np.abs(got - ref)[positive] / np.spacing(ref[positive])) <= 1.0
    np.testing.assert_array_equal(got[~positive], 0.0)


def test_exp_inline_special_values():
    x = np.array([np.inf, -np.inf, np.nan, 709.79, 800.0, -745.14, -1e308, 1e308])
    got = np.empty_like(x)
    _exp_batch(x, got)
    with np.errstate(over="ignore"):
        np.testing.assert_array_equal(got, np.exp(x))


def test_wide_vectors_follow_the_cpu_and_reach_the_machine_code():
    """The function attribute set by prefer_wide_vectors gives 512-bit code (or none)."""
    import llvmlite.binding as llvm

    has_avx512 = bool(llvm.get_host_cpu_features().get("avx512f", False))
    wanted = has_avx512 and os.environ.get("PENDUBOT_VECTOR_WIDTH", "512") != "256"
    assert wide_vectors_enabled() == wanted

    @numba.njit(error_model="numpy")
    def scale(x, out):
        prefer_wide_vectors()
        for i in range(x.shape[0]):
            out[i] = fma(x[i], 3.0, 1.0)

    x = np.arange(64.0)
    out = np.empty(64)
    scale(x, out)
    np.testing.assert_array_equal(out, 3 * x + 1)
    asm = next(iter(scale.inspect_asm().values()))
    assert ("zmm" in asm) == wanted


def test_noalias_compiler_drops_the_run_time_overlap_checks():
    """NoAliasCompiler marks the array arguments noalias: LLVM vectorises the loop without
    the run-time overlap checks ("vector.memcheck") that the default pipeline needs, which
    it gives up on past a handful of array pairs (the case of _rows_finish); the results
    are the same."""

    def body(a0, a1, a2, a3, b0, b1, b2, b3):
        for i in range(a0.shape[0]):
            s = a0[i] + a1[i] + a2[i] + a3[i]
            b0[i], b1[i], b2[i], b3[i] = s, s * a1[i], s * a2[i], s * a3[i]

    plain = numba.njit(error_model="numpy")(body)
    noalias = numba.njit(error_model="numpy", pipeline_class=NoAliasCompiler)(body)
    a = np.random.default_rng(0).standard_normal((4, 100))
    outs = []
    for f in (plain, noalias):
        b = np.empty((4, 100))
        f(*a, *b)
        outs.append(b)
    np.testing.assert_array_equal(outs[0], outs[1])
    np.testing.assert_array_equal(outs[1][1], (((a[0] + a[1]) + a[2]) + a[3]) * a[1])
    ir_plain = next(iter(plain.inspect_llvm().values()))
    ir_noalias = next(iter(noalias.inspect_llvm().values()))
    assert "vector.memcheck" in ir_plain
    assert "vector.memcheck" not in ir_noalias
    assert "x double>" in ir_noalias  # vectorised all the same


def test_fast_rows_leave_the_shift_range_and_still_match_the_scalar_kernel(params):
    """|h/2 dq| > SHIFT_MAX_ARG makes the SIMD loop give NaN: the row is recomputed."""
    h = 0.0025
    x = np.array([[1.5, 0.1, 0.0, 0.0], [1.5, 0.1, 2.1 * SHIFT_MAX_ARG / h, -300.0]])
    tau = np.array([1.0, -1.0])
    out = np.empty((4, 2))
    rk4_soa_kernel(np.ascontiguousarray(x.T), tau, h, 4, params.coefficients, out)
    for i in range(2):
        assert tuple(out[:, i]) == rk4_kernel(*x[i], tau[i], h, 4, params.coefficients)
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize(
    ("duration", "k_far", "k_near"),
    [
        # alpha k dt > SINCOS_MAX_ARG (default alpha 0.3, dt 0.01), past the capped table
        (1e9, int(1.5 * SINCOS_MAX_ARG / (0.3 * 0.01)), 10),
        # a 5-step episode (table of 6 entries) stepped on past its end without a reset
        (0.05, 7, 5),
    ],
)
def test_exosystem_past_the_table_matches_the_single_env(duration, k_far, k_near):
    """A step count past the batch's (sin, cos)(alpha k dt) table takes the computed sine,
    the checked one beyond SINCOS_MAX_ARG, as in the single env; the row still in the
    table (its last entry, for the short episode) is looked up."""
    kwargs = {"episode_duration": duration}
    batch = PendubotBatch(2, **kwargs)
    assert batch._exo_table.shape[1] - 1 < k_far + 1
    batch.reset_rows(np.arange(2))
    batch.k[:] = [k_far, k_near - 1]
    x0, w00 = batch.x.copy(), batch.w0.copy()
    batch.step(np.array([0.25, -0.5]))
    for i, (k, a) in enumerate(((k_far, 0.25), (k_near - 1, -0.5))):
        env = PendubotTrackEnv(**kwargs)
        env.reset(options={"state": x0[:, i], "exo_state": w00[:, i]})
        env._k = k
        obs, reward, *_ = env.step(np.array([a], dtype=np.float32))
        np.testing.assert_array_equal(batch.obs[i], obs)
        assert batch.reward[i] == reward
    assert np.all(np.isfinite(batch.obs))


def test_vector_width_256_keeps_llvm_default_and_the_same_results(tmp_path):
    """PENDUBOT_VECTOR_WIDTH=256 (fresh numba cache): no zmm code, and the very same states
    as this process's kernel (512-bit where the CPU has AVX-512)."""
    import subprocess
    import sys

    script = (
        "import numpy as np\n"
        "from pendubot_env._simd import wide_vectors_enabled\n"
        "from pendubot_env.integrators import rk4_soa_kernel\n"
        "from pendubot_env.params import PendubotParams\n"
        "rng = np.random.default_rng(4)\n"
        "x = np.vstack([1.5 + 0.3 * rng.standard_normal(64), 0.3 * rng.standard_normal(64),\n"
        "               rng.standard_normal((2, 64))])\n"
        "tau = rng.uniform(-4, 4, 64)\n"
        "out = np.empty((4, 64))\n"
        "rk4_soa_kernel(x, tau, 0.0025, 4, PendubotParams().coefficients, out)\n"
        "asm = next(iter(rk4_soa_kernel.inspect_asm().values()))\n"
        "print(int(wide_vectors_enabled()), int('zmm' in asm), out.tobytes().hex())\n"
    )
    env = dict(os.environ, PENDUBOT_VECTOR_WIDTH="256", NUMBA_CACHE_DIR=str(tmp_path))
    run = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    wide, zmm, states = run.stdout.split()
    assert (wide, zmm) == ("0", "0")
    rng = np.random.default_rng(4)
    x = np.vstack(
        [1.5 + 0.3 * rng.standard_normal(64), 0.3 * rng.standard_normal(64),
         rng.standard_normal((2, 64))]
    )  # fmt: skip
    tau = rng.uniform(-4, 4, 64)
    out = np.empty((4, 64))
    rk4_soa_kernel(x, tau, 0.0025, 4, PendubotParams().coefficients, out)
    assert out.tobytes().hex() == states  # the lanes compute the same arithmetic
