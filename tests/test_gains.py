"""Sliding-surface gains (eqs. (38)-(42))."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.gains import (
    PAPER_GAINS,
    SlidingGains,
    compute_gains,
    make_gains,
    sliding_closed_loop_matrix,
    sliding_linearisation,
)
from pendubot_env.params import PendubotParams

P = PendubotParams()


def hand_linearisation(params: PendubotParams) -> tuple[np.ndarray, np.ndarray]:
    """Derived by hand from the regular form at x_eq (docs/expert.md): with
    a = theta5 / D21(0), c0 = D22 / D21(0), zeta = (z2, z1, z3), input e4 = x'4 - pi'4."""
    _, th2, th3, _, th5 = params.theta
    d21 = th2 + th3
    a, c0 = th5 / d21, th2 / d21
    A = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [a, a, 0.0]])
    B = np.array([[1.0], [-c0], [-params.mu2 / d21]])
    return A, B


@pytest.mark.parametrize("params", [P, P.replace(mu1=0.03, mu2=0.02), P.scaled(I2=3.0)])
def test_linearisation_matches_hand_derivation(params: PendubotParams) -> None:
    A0, B0 = sliding_linearisation(params)
    A, B = hand_linearisation(params)
    # mu1 does not appear: the x'3 row is -h2 / D21, the elbow row only. The model's Jacobian
    # is analytic, so the tolerance covers rounding only
    np.testing.assert_allclose(A0, A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(B0, B, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "poles", [(-5.0, -5.0, -5.0), (-2.0, -3.0, -4.0), (-3 + 1j, -3 - 1j, -6.0), (-1.0, -1.0, -8.0)]
)
def test_gains_place_the_poles(poles: tuple[complex, ...]) -> None:
    g = compute_gains(poles, P)
    A = sliding_closed_loop_matrix(g, P)
    # compare characteristic polynomials (eigenvalues of a triple root are ill-conditioned:
    # an O(eps) perturbation moves them by O(eps^(1/3))); coefficients are O(1..125)
    np.testing.assert_allclose(np.poly(A), np.real(np.poly(poles)), rtol=1e-9, atol=1e-9)


def test_closed_loop_matrix_is_eq_42() -> None:
    """Eq. (42) written out with b = (1, -c0, 0) and A21 = c0 k2 (z4 = e4 + k2 z2)."""
    g = SlidingGains(1.5, 2.5, 3.5)
    A0, _ = hand_linearisation(P)
    a, c0 = A0[2, 0], -hand_linearisation(P)[1][1, 0]
    k1, k2, k3 = g.k1, g.k2, g.k3
    expected = np.array([[-k2, -k1, -k3], [c0 * k2, c0 * k1, 1 + c0 * k3], [a, a, 0.0]])
    np.testing.assert_allclose(sliding_closed_loop_matrix(g, P), expected, rtol=1e-12)


def test_paper_gains_are_hurwitz_but_do_not_place_minus_five_on_this_model() -> None:
    eig = np.linalg.eigvals(sliding_closed_loop_matrix(PAPER_GAINS, P))
    assert np.all(eig.real < 0)
    assert np.abs(eig + 5.0).max() > 1.0  # they place (-1.9, -8.4 +- 2.3j) here


def test_paper_gains_fit_the_same_structure() -> None:
    """The characteristic polynomial of eq. (42) is
    s^3 + (k2 - c0 k1) s^2 + a ((1 - c0) k3 - 1) s + a (k1 - k2). Solving the s^2 and s^0
    coefficients of (s + 5)^3 for (a, c0) with the printed gains must reproduce the s^1
    coefficient 75: the paper used this structure with other numbers (docs/expert.md)."""
    k1, k2, k3 = PAPER_GAINS.k1, PAPER_GAINS.k2, PAPER_GAINS.k3
    a = 125.0 / (k1 - k2)
    c0 = (k2 - 15.0) / k1
    # the printed gains have 5 significant digits: relative error ~1e-4 on k1 - k2 = 5.6
    # propagates to ~2e-3 on a; 0.2 % is the resolution of this check
    assert a * ((1 - c0) * k3 - 1) == pytest.approx(75.0, rel=2e-3)


def test_make_gains_and_bad_inputs() -> None:
    assert make_gains("paper") == PAPER_GAINS
    assert make_gains("computed") == compute_gains()
    with pytest.raises(ValueError, match="gains must be one of"):
        make_gains("printed")
    with pytest.raises(ValueError, match="3 values"):
        compute_gains((-1.0, -2.0))
    with pytest.raises(ValueError, match="conjugate"):
        compute_gains((-1 + 1j, -1 + 1j, -2.0))
    with pytest.raises(ValueError, match="finite"):
        compute_gains((np.nan, -1.0, -2.0))
    with pytest.raises(ValueError, match="k2"):
        SlidingGains(1.0, np.inf, 1.0)
    with pytest.raises(TypeError, match="k1"):
        SlidingGains("1", 1.0, 1.0)  # type: ignore[arg-type]
