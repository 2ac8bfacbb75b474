import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controllers.linear_regulator import (
    design_linear_regulator,
    linear_regulator_torque,
    lqr_gain,
    solve_francis,
)
from pendubot_env import PendubotParams
from pendubot_env.exosystem import exo_matrix
from pendubot_env.model import equilibria, jacobian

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


@pytest.mark.parametrize(
    "plant",
    [
        PendubotParams(),
        PendubotParams().scaled(m1=1.2, m2=1.2),
        PendubotParams().scaled(I1=1.5, I2=1.5),
        PendubotParams().replace(mu1=0.01, mu2=0.01),
    ],
)
@pytest.mark.parametrize("weights", [((10.0, 10.0, 1.0, 1.0), 1.0), ((1.0, 2.0, 3.0, 0.0), 0.3)])
def test_lqr_gain_is_python_controls_to_the_bit(plant, weights):
    """lqr_gain solves the Riccati equation with scipy instead of calling control.lqr (whose
    import costs most of a second): the same gain, bit for bit, as control.lqr's scipy path,
    so that the regulators' results do not move (exact equality: the same operations)."""
    import control

    A, B = jacobian(equilibria(plant)["up-up"], 0.0, plant)
    K, _, _ = control.lqr(A, B, np.diag(weights[0]), np.array([[weights[1]]]), method="scipy")
    np.testing.assert_array_equal(lqr_gain(plant, weights), np.asarray(K)[0])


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
