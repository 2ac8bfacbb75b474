import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controllers.linear_regulator import (
    design_linear_regulator,
    linear_regulator_torque,
    solve_francis,
)
from pendubot_env import PendubotParams
from pendubot_env.exosystem import exo_matrix
from pendubot_env.model import jacobian

UP = np.array([np.pi / 2, 0, 0, 0])


def test_francis_equations_are_satisfied(params):
    A, B = jacobian(UP, 0.0, params)
    S = exo_matrix(0.3)
    C = np.array([[0, 1.0, 0, 0]])
    Pi, Gamma = solve_francis(A, B, C, S, np.array([[0, 1.0]]))
    np.testing.assert_allclose(Pi @ S, A @ Pi + B @ Gamma, atol=1e-10)
    np.testing.assert_allclose(C @ Pi, [[0, 1.0]], atol=1e-14)


def test_lqr_gain_stabilises_the_linearisation(params):
    d = design_linear_regulator(params, 0.3)
    A, B = jacobian(UP, 0.0, params)
    assert np.max(np.linalg.eigvals(A - B @ d.K[None, :]).real) < -0.1


def test_tracking_error_vanishes_on_the_linearised_plant(params):
    """On the linear plant the Francis regulator tracks exactly: e(t) -> 0."""
    d = design_linear_regulator(params, 0.3)
    A, B = jacobian(UP, 0.0, params)
    S = exo_matrix(0.3)

    def rhs(_, z):
        xt, w = z[:4], z[4:]
        tau = linear_regulator_torque(xt + UP, w, d)
        return np.r_[A @ xt + B[:, 0] * tau, S @ w]

    sol = solve_ivp(
        rhs, (0, 30), np.r_[0.1, 0.05, 0, 0, 0, 0.2], rtol=1e-10, atol=1e-12, t_eval=[30.0]
    )
    e = sol.y[1, -1] - sol.y[5, -1]
    assert abs(e) < 1e-6


def test_batched_torque(params):
    d = design_linear_regulator(params, 0.3)
    x = UP + np.random.default_rng(0).uniform(-0.1, 0.1, (5, 4))
    w = np.tile([0.0, 1.0], (5, 1))
    tau = linear_regulator_torque(x, w, d)
    assert tau.shape == (5,)
    assert tau[2] == pytest.approx(float(linear_regulator_torque(x[2], w[2], d)))


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="Q must have shape"):
        solve_francis(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.eye(2), np.ones((2, 2)))
    with pytest.raises(ValueError, match="weights"):
        design_linear_regulator(PendubotParams(), 0.3, weights=((1.0, 1.0, 1.0, -1.0), 1.0))
