"""Zero-output manifolds: eqs. (21)-(22) exactly, eq. (23) to the ansatz's order."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.manifold import (
    PAPER_COEFFICIENTS,
    ZeroOutputManifold,
    computed_manifold,
    constraint_manifold,
    make_manifold,
    paper_manifold,
    regulator_residual,
)
from controllers.regular_form import regular_drift
from pendubot_env.exosystem import exo_propagate
from pendubot_env.model import mass_matrix
from pendubot_env.params import PendubotParams

P = PendubotParams()
ALPHA = 0.3


def circle(radius: float, n: int = 64) -> np.ndarray:
    th = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.1
    return radius * np.stack([np.sin(th), np.cos(th)], axis=-1)


def flow_derivative(fun, w: np.ndarray, alpha: float, h: float = 1e-5) -> np.ndarray:
    """d/dt fun(w(t)) at t = 0 along the exact exosystem flow (central difference).

    Truncation h^2/6 |d^3/dt^3| <= 1e-10 * 0.3^3 * O(1); round-off 1e-16 / 1e-5: < 1e-10.
    """
    return (fun(exo_propagate(w, alpha, h)) - fun(exo_propagate(w, alpha, -h))) / (2 * h)


MANIFOLDS = {
    "paper": paper_manifold(P, ALPHA),
    "constraint": constraint_manifold(P, ALPHA),
    "computed3": computed_manifold(P, ALPHA, order=3),
    "computed5": computed_manifold(P, ALPHA, order=5),
}


@pytest.mark.parametrize("name", list(MANIFOLDS))
def test_eqs_21_22_24_hold_exactly(name: str) -> None:
    m = MANIFOLDS[name]
    w = circle(1.0)
    pi, dpi = m.evaluate(w)
    np.testing.assert_array_equal(pi[:, 1], w[:, 1])  # eq. (24)
    np.testing.assert_allclose(pi[:, 3], -ALPHA * w[:, 0], rtol=1e-15)  # eq. (21)
    # the returned derivative is the derivative along the flow (independent finite difference)
    fd = flow_derivative(lambda v: m.evaluate(v)[0], w, ALPHA)
    np.testing.assert_allclose(dpi, fd, atol=1e-8)
    # eq. (22): f1(pi') = L_s pi1 and f2(pi') = L_s pi2, with f from the regular form
    f, _ = regular_drift(pi, P)
    np.testing.assert_allclose(f[:, 0], fd[:, 0], atol=1e-8)
    np.testing.assert_allclose(f[:, 1], fd[:, 1], atol=1e-8)
    # and the package's residual agrees (to rounding) on those two equations
    assert np.abs(regulator_residual(m, w)[:, :2]).max() < 1e-12


def eq23_residual(m: ZeroOutputManifold, w: np.ndarray) -> np.ndarray:
    """f3(pi'(w)) - d/dt pi'3(w(t)), computed independently of ``evaluate``'s dpi."""
    pi = m.evaluate(w)[0]
    f, _ = regular_drift(pi, m.params)
    return f[:, 2] - flow_derivative(lambda v: m.evaluate(v)[0][:, 2], w, m.alpha)


@pytest.mark.parametrize("order", [1, 3, 5])
def test_eq23_holds_to_the_ansatz_order(order: int) -> None:
    m = computed_manifold(P, ALPHA, order=order)
    r_big = np.abs(eq23_residual(m, circle(0.4))).max()
    r_small = np.abs(eq23_residual(m, circle(0.2))).max()
    # halving |w| must divide the residual by at least 2^(order+1) (it is O(|w|^(order+1)));
    # 0.5 of slack in the exponent allows for the next-order term at |w| = 0.4
    assert r_small > 0.0
    assert np.log2(r_big / r_small) > order + 1 - 0.5


def test_computed_matches_closed_form_first_order_and_symmetry() -> None:
    """Hand derivation: the degree-1 balance of eq. (23) gives
    pi1 = pi/2 + b w2 with b = -(theta5 + theta2 alpha^2) / (theta5 + (theta2 + theta3) alpha^2);
    with mu2 = 0, eq. (23) is invariant under w1 -> -w1, so w1-odd coefficients vanish."""
    _, th2, th3, _, th5 = P.theta
    b = -(th5 + th2 * ALPHA**2) / (th5 + (th2 + th3) * ALPHA**2)
    c = computed_manifold(P, ALPHA, order=5).pi1_coefficients
    assert c[0, 1] == pytest.approx(b, rel=1e-12)
    assert c[0, 0] == pytest.approx(np.pi / 2, rel=1e-15)
    assert np.abs(c[1::2, :]).max() < 1e-15


def test_computed_against_the_paper() -> None:
    a = computed_manifold(P, ALPHA, order=3).paper_order_coefficients()
    # a2: the paper prints -0.99828; the model gives -0.998144 (docs/expert.md): agreement to
    # 2e-4, i.e. within the paper's own approximation; a9 (w2^3) agrees to 2 % (printed -8.9727e-4)
    assert a[2] == pytest.approx(PAPER_COEFFICIENTS[2], abs=2e-4)
    assert a[9] == pytest.approx(PAPER_COEFFICIENTS[9], rel=0.02)


def test_computed_is_a_better_solution_than_the_paper() -> None:
    w = circle(1.0, 256)  # the paper's reference amplitude
    r_paper = np.abs(eq23_residual(MANIFOLDS["paper"], w)).max()
    r_cubic = np.abs(eq23_residual(MANIFOLDS["computed3"], w)).max()
    r_quintic = np.abs(eq23_residual(MANIFOLDS["computed5"], w)).max()
    assert r_cubic < r_paper / 3 and r_quintic < r_cubic / 10


@pytest.mark.parametrize(
    ("params", "alpha"), [(P.scaled(m2=1.2, lc2=0.9), 0.5), (P.replace(mu2=0.01), 0.3)]
)
def test_computed_for_other_params_and_alpha(params: PendubotParams, alpha: float) -> None:
    m = computed_manifold(params, alpha, order=5)
    r_small = np.abs(eq23_residual(m, circle(0.2))).max()
    r_big = np.abs(eq23_residual(m, circle(0.4))).max()
    assert np.log2(r_big / r_small) > 5.5
    if params.mu2 > 0:  # viscous friction brings in the w1-odd monomials
        assert abs(m.pi1_coefficients[1, 0]) > 1e-6


def test_constraint_pi3() -> None:
    w = circle(1.0)
    pi, _ = MANIFOLDS["constraint"].evaluate(w)
    D = mass_matrix(w[:, 1], P)
    c = D[:, 1, 1] / D[:, 1, 0]
    np.testing.assert_allclose(pi[:, 0], np.pi / 2 - w[:, 1], rtol=1e-15)
    np.testing.assert_allclose(pi[:, 2], ALPHA * w[:, 0] * (1 - c), rtol=1e-12, atol=1e-15)


def test_paper_coefficients_and_monomial_order() -> None:
    m = MANIFOLDS["paper"]
    assert m.paper_order_coefficients() == PAPER_COEFFICIENTS
    w = np.array([0.3, -0.7])
    a = PAPER_COEFFICIENTS
    w1, w2 = w
    expected = (
        a[0]
        + a[1] * w1
        + a[2] * w2
        + a[3] * w1**2
        + a[4] * w1 * w2
        + a[5] * w2**2
        + a[6] * w1**3
        + a[7] * w1**2 * w2
        + a[8] * w1 * w2**2
        + a[9] * w2**3
    )
    assert float(m.pi1(w)) == pytest.approx(expected, rel=1e-14)


def test_batched_and_unbatched() -> None:
    m = MANIFOLDS["computed5"]
    w = circle(0.8, 7)
    pi, dpi = m.evaluate(w)
    for i in range(7):
        pi_i, dpi_i = m.evaluate(w[i])
        np.testing.assert_allclose(pi_i, pi[i], rtol=1e-14)
        np.testing.assert_allclose(dpi_i, dpi[i], rtol=1e-14)


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="manifold must be one of"):
        make_manifold("exact")
    with pytest.raises(ValueError, match="order"):
        computed_manifold(order=0)
    with pytest.raises(ValueError, match="alpha"):
        paper_manifold(alpha=-1.0)
    with pytest.raises(ValueError, match="w"):
        MANIFOLDS["paper"].evaluate([0.0, np.nan])
    with pytest.raises(ValueError, match="shape"):
        MANIFOLDS["paper"].evaluate([0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="i \\+ j > n"):
        ZeroOutputManifold(np.ones((2, 2)), 0.3, P)
