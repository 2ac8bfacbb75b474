import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from pendubot_env import exosystem as X  # noqa: N812


def test_transition_is_the_matrix_exponential():
    for alpha, t in [(0.3, 1.7), (1.0, 10.0), (2.5, 0.01)]:
        np.testing.assert_allclose(
            X.exo_transition(alpha, t), expm(X.exo_matrix(alpha) * t), atol=1e-13
        )


def test_propagation_solves_the_ode():
    w0 = np.array([0.3, -0.7])
    alpha = 0.3
    t = np.linspace(0, 30, 31)
    sol = solve_ivp(
        lambda _, w: X.exo_matrix(alpha) @ w, (0, 30), w0, t_eval=t, rtol=1e-12, atol=1e-14
    )
    np.testing.assert_allclose(X.exo_propagate(w0, alpha, t), sol.y.T, atol=1e-9)


def test_phase_and_amplitude_give_a_cosine_reference():
    w0 = X.exo_initial_state(0.8, 0.4)
    t = np.linspace(0, 20, 50)
    r = X.reference(X.exo_propagate(w0, 0.3, t))
    np.testing.assert_allclose(r, 0.8 * np.cos(0.3 * t + 0.4), atol=1e-14)
    # the paper's start: w(0) = (0, 1)
    np.testing.assert_allclose(X.exo_initial_state(1.0, 0.0), [0.0, 1.0], atol=0)


def test_reference_derivatives_follow_the_exosystem():
    w = np.array([0.2, 0.9])
    r, dr, ddr = X.reference_derivatives(w, 0.3)
    assert r == 0.9 and dr == pytest.approx(-0.3 * 0.2) and ddr == pytest.approx(-0.09 * 0.9)


def test_bad_arguments():
    with pytest.raises(ValueError, match="alpha"):
        X.exo_propagate([0, 1], -1.0, 1.0)
    with pytest.raises(ValueError, match="w must have shape"):
        X.exo_propagate([0, 1, 2], 0.3, 1.0)
    with pytest.raises(ValueError, match="t must be finite"):
        X.exo_propagate([0, 1], 0.3, np.nan)
