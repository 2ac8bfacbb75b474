"""The regular form (eqs. (14)-(16)) against the direct model of pendubot_env.model."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.regular_form import (
    c_ratio,
    c_ratio_derivative,
    from_regular,
    g4,
    regular_drift,
    regular_dynamics,
    to_regular,
)
from pendubot_env.model import forward_dynamics, jacobian, mass_matrix
from pendubot_env.params import PendubotParams

P = PendubotParams()


def random_states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.empty((n, 4))
    x[:, 0] = np.pi / 2 + rng.uniform(-1.2, 1.2, n)
    x[:, 1] = rng.uniform(-1.4, 1.4, n)  # inside the admissible region |q2| < pi/2
    x[:, 2:] = rng.uniform(-3.0, 3.0, (n, 2))
    return x


def test_round_trip() -> None:
    x = random_states(200)
    # pure arithmetic on O(1) numbers: a few ulps
    np.testing.assert_allclose(from_regular(to_regular(x, P), P), x, rtol=0, atol=1e-13)


def test_c_ratio_from_mass_matrix() -> None:
    q2 = np.linspace(-1.5, 1.5, 31)
    D = mass_matrix(q2, P)
    np.testing.assert_allclose(c_ratio(q2, P), D[:, 1, 1] / D[:, 1, 0], rtol=1e-14)
    # derivative by central differences, h = 1e-6: truncation ~h^2 c''' ~ 1e-12
    h = 1e-6
    fd = (c_ratio(q2 + h, P) - c_ratio(q2 - h, P)) / (2 * h)
    np.testing.assert_allclose(c_ratio_derivative(q2, P), fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("params", [P, P.replace(mu1=0.02, mu2=0.01), P.scaled(m2=1.3, I2=0.7)])
def test_regular_dynamics_match_direct_model(params: PendubotParams) -> None:
    """d/dt phi(x(t)) along the direct dynamics equals f(x') + g4 tau, for any torque."""
    x = random_states(300, seed=1)
    tau = np.random.default_rng(2).uniform(-4.0, 4.0, 300)
    fx = forward_dynamics(x, tau, params)
    h = 1e-6
    # central difference of the map along the vector field: error O(h^2 |D^3 phi| |f|^3)
    # ~ 1e-12 * 1e3 plus round-off ~ 1e-16 * 10 / 1e-6; 1e-6 absolute is a safe bound
    dphi = (to_regular(x + h * fx, params) - to_regular(x - h * fx, params)) / (2 * h)
    xr = to_regular(x, params)
    np.testing.assert_allclose(regular_dynamics(xr, tau, params), dphi, rtol=1e-7, atol=1e-6)


def test_f3_needs_the_c_prime_term() -> None:
    """Without c'(q2) dq2^2 (the printed f3) the regular form is wrong when dq2 != 0."""
    x = random_states(100, seed=3)
    x[:, 3] = 2.0  # dq2 = 2 rad/s
    x[:, 1] = 0.8  # sin q2 large, so c'(q2) is not small
    fx = forward_dynamics(x, 0.0, P)
    h = 1e-6
    dphi = (to_regular(x + h * fx, P) - to_regular(x - h * fx, P)) / (2 * h)
    f, _ = regular_drift(to_regular(x, P), P)
    printed = f[:, 2] - c_ratio_derivative(x[:, 1], P) * x[:, 3] ** 2
    assert np.all(np.abs(printed - dphi[:, 2]) > 1e-2)
    np.testing.assert_allclose(f[:, 2], dphi[:, 2], atol=1e-6)


def test_g4_is_the_input_column_and_negative() -> None:
    q2 = np.linspace(-1.55, 1.55, 41)
    x = np.stack([np.full_like(q2, 1.0), q2, np.zeros_like(q2), np.zeros_like(q2)], axis=-1)
    _, B = jacobian(x, 0.0, P)
    np.testing.assert_allclose(g4(q2, P), B[:, 3, 0], rtol=1e-12)
    assert np.all(g4(q2, P) < 0.0)
    # the torque does not enter x'3: d(dq1 + c dq2)/dtau = B3 + c B4 = 0
    np.testing.assert_allclose(B[:, 2, 0] + c_ratio(q2, P) * B[:, 3, 0], 0.0, atol=1e-10)


def test_batched_equals_unbatched() -> None:
    x = random_states(5, seed=4)
    xr = to_regular(x, P)
    f, g = regular_drift(xr, P)
    for i in range(5):
        fi, gi = regular_drift(xr[i], P)
        np.testing.assert_array_equal(fi, f[i])
        assert gi == g[i]


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="x"):
        to_regular([1.0, 2.0, 3.0], P)
    with pytest.raises(ValueError, match="finite"):
        to_regular([np.nan, 0.0, 0.0, 0.0], P)
    with pytest.raises(TypeError, match="params"):
        to_regular([1.0, 0.0, 0.0, 0.0], {"m1": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tau"):
        regular_dynamics([1.0, 0.0, 0.0, 0.0], np.inf, P)
