"""RK4 with the torque held over the control period, against a tight-tolerance reference."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pendubot_env import PendubotParams
from pendubot_env.integrators import DEFAULT_SUBSTEPS, rk4_step
from pendubot_env.model import equilibria, forward_dynamics, jacobian

DT = 0.01  # the env's default control period
UP = np.array([np.pi / 2, 0.0, 0.0, 0.0])


def reference_step(x, tau, dt, p):
    """One control period with DOP853 at rtol 1e-10 (the torque is constant within it)."""
    sol = solve_ivp(
        lambda _, y: forward_dynamics(y, tau, p),
        (0.0, dt),
        x,
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
    )
    return sol.y[:, -1]


def lqr_gain(p):
    import control

    A, B = jacobian(UP, 0.0, p)
    K, _, _ = control.lqr(A, B, np.diag([10.0, 10.0, 1.0, 1.0]), 1.0)
    return np.asarray(K)[0]


def closed_loop(x0, p, K, step, n):
    """Sampled LQR feedback plus a smooth excitation: keeps the arm near upright for 2 s."""
    x = x0.copy()
    out = []
    for i in range(n):
        t = i * DT
        tau = float(-K @ (x - UP) + 0.3 * np.sin(3 * t) + 0.1 * np.cos(7 * t))
        x = step(x, tau)
        out.append(x)
    return np.array(out)


def test_default_settings_within_1e6_rad_over_2s_near_upright(rng):
    p = PendubotParams()
    K = lqr_gain(p)
    worst = 0.0
    for _ in range(4):
        x0 = UP + rng.uniform(-0.05, 0.05, 4)
        ref = closed_loop(x0, p, K, lambda x, u: reference_step(x, u, DT, p), 200)
        rk = closed_loop(x0, p, K, lambda x, u: rk4_step(x, u, DT, p), 200)
        assert np.max(np.abs(ref[:, :2] - UP[:2])) < 0.5  # it stayed near upright
        worst = max(worst, np.max(np.abs(rk[:, :2] - ref[:, :2])))
    assert worst < 1e-6, worst


def test_open_loop_fall_is_accurate_while_in_the_admissible_region(rng):
    """Open loop the arm leaves |q2| < pi/2 within ~0.3 s; up to then the error is < 1e-6 rad."""
    p = PendubotParams()
    for _ in range(3):
        x = UP + rng.uniform(-0.1, 0.1, 4)
        y = x.copy()
        for i in range(200):
            tau = 0.3 * np.sin(3 * i * DT)
            y = reference_step(y, tau, DT, p)
            x = rk4_step(x, tau, DT, p)
            if abs(y[1]) >= np.pi / 2 or abs(y[0] - np.pi / 2) >= np.pi / 2:
                break
            assert np.max(np.abs(x[:2] - y[:2])) < 1e-6


def test_fourth_order_convergence(params):
    x0 = np.array([1.3, 0.2, 0.0, 0.0])
    ref = x0.copy()
    for _ in range(10):
        ref = reference_step(ref, 0.5, DT, params)
    errs = []
    for n in (1, 2, 4):
        x = x0.copy()
        for _ in range(10):
            x = rk4_step(x, 0.5, DT, params, substeps=n)
        errs.append(np.max(np.abs(x - ref)))
    # halving the step divides a 4th-order global error by ~16 (allow 10..22)
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(10 < r < 22 for r in ratios), ratios


def test_batched_equals_single(params, rng):
    X = UP + rng.uniform(-0.3, 0.3, (16, 4))
    tau = rng.uniform(-2, 2, 16)
    batch = rk4_step(X, tau, DT, params)
    for i in range(16):
        np.testing.assert_array_equal(batch[i], rk4_step(X[i], tau[i], DT, params))
    assert DEFAULT_SUBSTEPS >= 1


def test_equilibrium_stays_put(params):
    x = equilibria(params)["up-up"]
    # cos(pi/2) is 6e-17 in floating point, so the rest point is exact to ~1e-16
    np.testing.assert_allclose(rk4_step(x, 0.0, DT, params), x, atol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt must be"),
        ({"dt": np.nan}, "dt must be"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 1.5}, "substeps"),
    ],
)
def test_bad_arguments(params, kwargs, match):
    args = {"dt": DT, "substeps": 1, **kwargs}
    with pytest.raises((ValueError, TypeError), match=match):
        rk4_step(UP, 0.0, args["dt"], params, substeps=args["substeps"])


def numpy_rk4(x, tau, dt, p, n=DEFAULT_SUBSTEPS):
    """Classical RK4 in numpy on forward_dynamics (friction terms always evaluated)."""
    h = dt / n
    for _ in range(n):
        k1 = forward_dynamics(x, tau, p)
        k2 = forward_dynamics(x + 0.5 * h * k1, tau, p)
        k3 = forward_dynamics(x + 0.5 * h * k2, tau, p)
        k4 = forward_dynamics(x + h * k3, tau, p)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@pytest.mark.parametrize(
    "friction",
    [{}, {"mu1": 0.05}, {"mu2": 0.05}, {"coulomb1": 0.05}, {"coulomb2": 0.05}],
)
def test_kernels_apply_each_friction_term(friction, rng):
    """Each friction term reaches the compiled kernel. Against numpy RK4 on
    forward_dynamics: 1e-12 (rounding of 16 evaluations, fused and unfused products and the
    inline sine; the friction terms move the state by ~1e-5)."""
    p = PendubotParams(**friction)
    X = UP + rng.uniform(-0.5, 0.5, (64, 4)) * [1.0, 1.0, 10.0, 10.0]
    tau = rng.uniform(-2, 2, 64)
    got = rk4_step(X, tau, DT, p)
    want = numpy_rk4(X, tau, DT, p)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    if friction:  # the term matters at this tolerance
        assert np.abs(got - rk4_step(X, tau, DT, PendubotParams())).max() > 1e-7
    for i in range(0, 64, 9):  # the scalar kernel (the single env's) agrees bit for bit
        np.testing.assert_array_equal(rk4_step(X[i], tau[i], DT, p), got[i])
