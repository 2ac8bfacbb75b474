"""Physics invariants of the model, checked against independent computations."""

import numpy as np
import pytest

from pendubot_env import PendubotParams
from pendubot_env import model as M  # noqa: N812
from pendubot_env.integrators import rk4_step


def random_states(rng, n, spread=np.pi):
    x = rng.uniform(-spread, spread, size=(n, 4))
    x[:, 2:] *= 3.0  # velocities up to ~10 rad/s
    return x


def geometric_energy(x, p):
    """Kinetic + potential energy from the link geometry (centres of mass), not from D(q)."""
    q1, q2, dq1, dq2 = x.T
    # centre-of-mass velocities by differentiating positions (lc1 (cos q1, sin q1), ...)
    v1 = p.lc1 * dq1
    vx2 = -p.l1 * np.sin(q1) * dq1 - p.lc2 * np.sin(q1 + q2) * (dq1 + dq2)
    vy2 = p.l1 * np.cos(q1) * dq1 + p.lc2 * np.cos(q1 + q2) * (dq1 + dq2)
    ke = 0.5 * p.m1 * v1**2 + 0.5 * p.I1 * dq1**2
    ke += 0.5 * p.m2 * (vx2**2 + vy2**2) + 0.5 * p.I2 * (dq1 + dq2) ** 2
    pe = p.m1 * p.g * p.lc1 * np.sin(q1) + p.m2 * p.g * (
        p.l1 * np.sin(q1) + p.lc2 * np.sin(q1 + q2)
    )
    return ke, pe


def test_mass_matrix_is_symmetric_positive_definite(params, rng):
    D = M.mass_matrix(rng.uniform(-np.pi, np.pi, 500), params)
    assert D.shape == (500, 2, 2)
    np.testing.assert_array_equal(D, np.swapaxes(D, -1, -2))
    assert np.all(np.linalg.eigvalsh(D) > 0.0)


def test_energy_matches_link_geometry(params, rng):
    # Independent check of D(q) and of the potential: ke/pe from the centres of mass.
    x = random_states(rng, 200)
    ke, pe = geometric_energy(x, params)
    np.testing.assert_allclose(M.kinetic_energy(x, params), ke, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(M.potential_energy(x, params), pe, rtol=1e-12, atol=1e-14)


def test_gravity_is_the_gradient_of_the_potential(params, rng):
    x = random_states(rng, 50)
    h = 1e-6
    for j in range(2):
        dx = np.zeros(4)
        dx[j] = h
        fd = (M.potential_energy(x + dx, params) - M.potential_energy(x - dx, params)) / (2 * h)
        # central differences: error O(h^2 * V''') ~ 1e-12; 1e-8 leaves room for rounding
        np.testing.assert_allclose(M.gravity(x, params)[:, j], fd, atol=1e-8)


@pytest.mark.parametrize(
    "p",
    [PendubotParams(), PendubotParams(mu1=0.03, mu2=0.01, coulomb1=0.02, coulomb2=0.005)],
    ids=["frictionless", "friction"],
)
def test_power_balance_holds_pointwise(p, rng):
    """dE/dt along the dynamics equals dq1 tau - dq . F(dq): catches sign and unit errors."""
    x = random_states(rng, 300)
    tau = rng.uniform(-4, 4, size=300)
    f = M.forward_dynamics(x, tau, p)
    eps = 1e-6
    dEdt = (M.energy(x + eps * f, p) - M.energy(x - eps * f, p)) / (2 * eps)
    P = M.power_input(x, tau, p)
    # central difference of a smooth function: relative error ~ eps^2; 1e-7 absolute covers
    # rounding of energies of order 1 J divided by 2 eps.
    np.testing.assert_allclose(dEdt, P, atol=1e-7, rtol=1e-7)


def energy_drift(p, h):
    x = np.array([np.pi / 2 + 0.3, -0.4, 0.5, -1.0])
    E0 = M.energy(x, p)
    drift = 0.0
    for _ in range(round(2.0 / h)):  # 2 s, swinging through large angles
        x = rk4_step(x, 0.0, h, p, substeps=1)
        drift = max(drift, abs(M.energy(x, p) - E0))
    return drift


def test_unforced_frictionless_plant_conserves_energy(params):
    d1, d2 = energy_drift(params, 1e-3), energy_drift(params, 5e-4)
    # The only energy change is RK4's truncation error: small (< 1e-6 J against ~1 J of
    # energy exchanged) and 4th order in h (halving h divides it by ~16; demand > 8).
    assert d1 < 1e-6
    assert d2 < d1 / 8


def test_jacobian_matches_finite_differences(rng):
    p = PendubotParams(mu1=0.02, mu2=0.01)
    for x in random_states(rng, 20):
        tau = rng.uniform(-3, 3)
        A, B = M.jacobian(x, tau, p)
        assert A.shape == (4, 4) and B.shape == (4, 1)
        h = 1e-6
        A_fd = np.empty((4, 4))
        for j in range(4):
            d = np.zeros(4)
            d[j] = h
            A_fd[:, j] = (M.forward_dynamics(x + d, tau, p) - M.forward_dynamics(x - d, tau, p)) / (
                2 * h
            )
        B_fd = (M.forward_dynamics(x, tau + h, p) - M.forward_dynamics(x, tau - h, p)) / (2 * h)
        # central differences, f of order 1e2: truncation ~h^2 f''' and rounding ~1e-16 f / h
        np.testing.assert_allclose(A, A_fd, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(B[:, 0], B_fd, rtol=1e-6, atol=1e-8)


def test_jacobian_is_batched(params, rng):
    x = random_states(rng, 7)
    A, B = M.jacobian(x, np.zeros(7), params)
    assert A.shape == (7, 4, 4) and B.shape == (7, 4, 1)
    A3, B3 = M.jacobian(x[3], 0.0, params)
    np.testing.assert_allclose(A[3], A3, rtol=1e-14)
    np.testing.assert_allclose(B[3], B3, rtol=1e-14)


def test_upright_linearisation_is_unstable_with_input_on_the_shoulder(params):
    A, B = M.jacobian(M.equilibria(params)["up-up"], 0.0, params)
    eig = np.linalg.eigvals(A)
    assert np.max(eig.real) > 1.0  # the upright position is open-loop unstable
    # B = D^-1 (1, 0): link 2 is accelerated the opposite way (g4 < 0: the paper's regular form)
    assert B[2, 0] > 0 and B[3, 0] < 0
    # controllable from the shoulder torque
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(4)])
    assert np.linalg.matrix_rank(ctrb) == 4


def test_equilibria_are_rest_points(params):
    for name, xe in M.equilibria(params).items():
        np.testing.assert_allclose(
            M.forward_dynamics(xe, 0.0, params), 0.0, atol=1e-12, err_msg=name
        )
    x = M.equilibria(params)["up-up"]
    assert np.linalg.norm(M.forward_dynamics(x + [0.01, 0, 0, 0], 0.0, params)) > 1e-3


def test_forward_dynamics_solves_the_equation_of_motion(rng):
    p = PendubotParams(mu1=0.05, mu2=0.02, coulomb1=0.01)
    x = random_states(rng, 100)
    tau = rng.uniform(-4, 4, 100)
    f = M.forward_dynamics(x, tau, p)
    D = M.mass_matrix(x[:, 1], p)
    lhs = (
        np.einsum("nij,nj->ni", D, f[:, 2:]) + M.coriolis(x, p) + M.gravity(x, p) + M.friction(x, p)
    )
    np.testing.assert_allclose(lhs[:, 0], tau, atol=1e-12)
    np.testing.assert_allclose(lhs[:, 1], 0.0, atol=1e-12)


@pytest.mark.parametrize("bad", [[0.0, 0.0, 0.0], [np.nan, 0, 0, 0], [[1, 2, 3]], "abc"])
def test_bad_state_raises(params, bad):
    with pytest.raises((ValueError, TypeError), match="x"):
        M.forward_dynamics(bad, 0.0, params)


def test_bad_torque_raises(params):
    with pytest.raises(ValueError, match="tau must be finite"):
        M.forward_dynamics([1.0, 0, 0, 0], np.inf, params)
