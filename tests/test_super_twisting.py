"""Sliding surface, super-twisting (explicit and implicit) and the first-order law."""

from __future__ import annotations

import numpy as np
import pytest

from agents.evaluation.paper import (
    PAPER_EXO_STATE,
    PAPER_STATE,
    simulate_closed_loop,
    tracking_metrics,
)
from controllers.gains import PAPER_GAINS, compute_gains
from controllers.manifold import computed_manifold, paper_manifold
from controllers.policy import SuperTwistingExpert
from controllers.regular_form import from_regular
from controllers.super_twisting import (
    SlidingSurface,
    SuperTwistingGains,
    first_order_smc,
    g4_bounds,
    super_twisting_explicit,
    super_twisting_gain_conditions,
    super_twisting_implicit,
)
from pendubot_env.exosystem import exo_propagate
from pendubot_env.model import forward_dynamics
from pendubot_env.params import PendubotParams

P = PendubotParams()
ST = SuperTwistingGains()  # the paper's M1 = -1, M2 = -1.5
SURF = SlidingSurface(paper_manifold(P), PAPER_GAINS)


def test_explicit_law_by_hand() -> None:
    # sigma = 0.04: tau = -M1 sqrt(0.04) + u1 = 0.2 + 0.1; u1 += -M2 * dt = +1.5e-3
    tau, u1 = super_twisting_explicit(0.04, 0.1, 1e-3, ST, 4.0)
    assert float(tau) == pytest.approx(0.3, rel=1e-14)
    assert float(u1) == pytest.approx(0.1015, rel=1e-14)
    tau, u1 = super_twisting_explicit(np.array([-0.09, 0.0]), np.array([0.0, 0.2]), 0.01, ST, 4.0)
    np.testing.assert_allclose(tau, [-0.3, 0.2], rtol=1e-14)
    np.testing.assert_allclose(u1, [-0.015, 0.2], rtol=1e-14)


def test_saturation_and_anti_windup() -> None:
    tau, u1 = super_twisting_explicit(100.0, 3.999, 0.01, ST, 4.0)
    assert float(tau) == 4.0  # 10 + 3.999 saturated
    assert float(u1) == 4.0  # the integral is clamped to +-tau_max


def test_implicit_solves_the_implicit_equations() -> None:
    """Check the closed form against its defining equations (independent of the formula):
    sigma+ = sigma + h (a + g tau), tau = -M1 |sigma+|^(1/2) sign(sigma+) + u1+,
    u1+ = u1 - h M2 lam with lam = sign(sigma+) if sigma+ != 0, lam in [-1, 1] otherwise."""
    rng = np.random.default_rng(0)
    n = 2000
    h = 0.01
    sigma = rng.normal(0.0, 1.0, n) * 10.0 ** rng.uniform(-6, 0, n)
    a = rng.normal(0.0, 5.0, n)
    g = -rng.uniform(25.0, 85.0, n)
    u1 = rng.uniform(-1.0, 1.0, n)
    tau, u1n = super_twisting_implicit(sigma, a, g, u1, h, ST, 1e9)  # no saturation
    s_next = sigma + h * (a + g * tau)
    lam = (u1 - u1n) / (h * ST.M2)
    np.testing.assert_allclose(
        tau, -ST.M1 * np.sqrt(np.abs(s_next)) * np.sign(s_next) + u1n, atol=1e-6
    )
    assert np.all(np.abs(lam) <= 1.0 + 1e-12)
    moving = np.abs(s_next) > 1e-9
    np.testing.assert_allclose(lam[moving], np.sign(s_next[moving]), atol=1e-9)
    assert np.count_nonzero(~moving) > 10  # the zero set is reached for part of the samples


def test_implicit_is_exact_on_a_scalar_plant_and_explicit_chatters() -> None:
    """d sigma/dt = a + g tau with constant a, g (integrated exactly): the implicit scheme
    reaches sigma = 0 exactly in finite time; the explicit one keeps a band."""
    a, g, h = 30.0, -80.0, 0.01
    s_i = s_e = 0.5
    u_i = u_e = 0.0
    band_e = []
    for k in range(400):
        tau, u_i = super_twisting_implicit(s_i, a, g, u_i, h, ST, 4.0)
        s_i = s_i + h * (a + g * float(tau))
        tau, u_e = super_twisting_explicit(s_e, u_e, h, ST, 4.0)
        s_e = s_e + h * (a + g * float(tau))
        if k > 300:
            band_e.append(abs(s_e))
            assert abs(s_i) < 1e-12
    assert max(band_e) > 1e-2


def test_first_order_law() -> None:
    np.testing.assert_array_equal(first_order_smc([-0.1, 0.0, 2.0], -3.0, 4.0), [-3.0, 0.0, 3.0])
    np.testing.assert_array_equal(first_order_smc([1.0], -9.0, 4.0), [4.0])
    with pytest.raises(ValueError, match="K"):
        first_order_smc(1.0, 0.0, 4.0)


def test_sigma_vanishes_on_the_manifold() -> None:
    w = exo_propagate(np.array(PAPER_EXO_STATE), 0.3, np.linspace(0, 20, 50))
    pi, _ = SURF.manifold.evaluate(w)
    x = from_regular(pi, P)
    np.testing.assert_allclose(SURF.sigma(x, w), 0.0, atol=1e-12)
    np.testing.assert_allclose(SURF.errors(x, w), 0.0, atol=1e-12)


@pytest.mark.parametrize("manifold", [paper_manifold(P), computed_manifold(P, 0.3, 5)])
def test_sigma_dynamics_match_the_flow(manifold) -> None:
    """a + g tau equals d sigma/dt along the direct model and the exosystem (central FD)."""
    surf = SlidingSurface(manifold, compute_gains())
    rng = np.random.default_rng(1)
    n = 50
    x = np.column_stack(
        [
            np.pi / 2 + rng.uniform(-0.5, 0.5, n),
            rng.uniform(-1, 1, n),
            rng.uniform(-2, 2, n),
            rng.uniform(-2, 2, n),
        ]
    )
    w = rng.uniform(-0.7, 0.7, (n, 2))
    tau = rng.uniform(-4, 4, n)
    _, a, g = surf.sigma_dynamics(x, w)
    h = 1e-6
    fx = forward_dynamics(x, tau, P)
    fd = (
        surf.sigma(x + h * fx, exo_propagate(w, 0.3, h))
        - surf.sigma(x - h * fx, exo_propagate(w, 0.3, -h))
    ) / (2 * h)
    # truncation h^2 |sigma'''| ~ 1e-12 * 1e4; round-off ~ 1e-16 * 100 / 1e-6
    np.testing.assert_allclose(a + g * tau, fd, rtol=1e-6, atol=1e-5)


def test_surface_batches_like_rows() -> None:
    x = np.array([[1.3, 0.2, 0.1, -0.3], [1.6, -0.4, 0.0, 0.2]])
    w = np.array([[0.0, 1.0], [0.5, 0.2]])
    s = SURF.sigma(x, w)
    assert s.shape == (2,)
    for i in range(2):
        assert float(SURF.sigma(x[i], w[i])) == pytest.approx(s[i], rel=1e-14)
    with pytest.raises(ValueError, match="batch"):
        SURF.sigma(x, np.zeros((3, 2)))


def test_gain_conditions() -> None:
    # by hand: k1 = 3 > 2 delta = 2; k2_min = 3 (5*1*3 + 4) / (2 (3 - 2)) = 28.5
    c = super_twisting_gain_conditions(SuperTwistingGains(-3.0, -10.0), g_min=1.0, delta=1.0)
    assert (c.k1, c.k1_min, c.k2_min, c.satisfied) == (3.0, 2.0, 28.5, False)
    assert super_twisting_gain_conditions(SuperTwistingGains(-3.0, -30.0), 1.0, 1.0).satisfied
    # |g4| at q2 = pi/2 (D21 = theta2) is 1 / (theta1 - theta2); at q2 = 0 it is the maximum
    th1, th2, th3 = P.theta[:3]
    lo, hi = g4_bounds(P)
    assert lo == pytest.approx(1.0 / (th1 - th2), rel=1e-9)
    d21 = th2 + th3
    assert hi == pytest.approx(d21 / ((th1 + 2 * th3) * th2 - d21**2), rel=1e-12)


def test_st_gains_validation() -> None:
    with pytest.raises(ValueError, match="same sign"):
        SuperTwistingGains(-1.0, 1.5)
    with pytest.raises(ValueError, match="M1"):
        SuperTwistingGains(np.nan, -1.0)
    with pytest.raises(ValueError, match="dt"):
        super_twisting_explicit(0.1, 0.0, 0.0, ST, 4.0)
    with pytest.raises(ValueError, match="sigma"):
        super_twisting_explicit(np.nan, 0.0, 0.01, ST, 4.0)


@pytest.mark.slow
def test_first_order_law_chatters_and_super_twisting_does_not() -> None:
    """Contract: at the same dt the first-order law's torque TV/s is >= 10x the ST's."""
    dt = 0.002  # a 30 s run costs ~1.5 s per law at this rate
    tv = {}
    for law in ("super_twisting", "first_order"):
        e = SuperTwistingExpert(dt=dt, law=law)
        tr = simulate_closed_loop(e, PAPER_STATE, PAPER_EXO_STATE, 30.0)
        m = tr["t"] >= 10.0
        tv[law] = np.abs(np.diff(tr["tau"][m])).sum() / 20.0
        assert tracking_metrics(tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"])[
            "torque_tv_per_s"
        ] == pytest.approx(tv[law], rel=1e-3)
    assert tv["first_order"] >= 10.0 * tv["super_twisting"]


@pytest.mark.parametrize("manifold", ["paper", "computed", "constraint"])
@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_compiled_implicit_law_equals_the_numpy_definition(manifold, dt) -> None:
    """controllers/_compiled.py against sigma_dynamics + super_twisting_implicit (numpy), on
    20000 random rows each: starts far from the manifold, wound-up integrals, torques both
    saturated and not, samples inside and outside the implicit solve's zero set.

    Tolerance 1e-10 absolute on sigma, tau (N m) and u1 (N m), 1e-10 relative: the two differ
    only by rounding (the compiled dynamics fuse their products, the manifold polynomials are
    summed in another order), which reaches ~1e-13 in sigma (terms up to ~1e2 rad/s) and in
    the drift a (~1e4, times h) and is not amplified by more than ~1e2 in the implicit solve
    (d tau / d xi <= 1 / (h K1), d u1 / d xi = 1 / (h g) inside the zero set), so 1e-10
    leaves a margin of ~200 over the largest difference seen (5e-13 in tau) while a wrong
    sign, gain or term gives differences far above it.
    """
    from controllers._compiled import implicit_super_twisting_batch

    expert = SuperTwistingExpert(manifold=manifold, discretisation="implicit", dt=dt)
    rng = np.random.default_rng(17)
    n = 20000
    obs = np.column_stack([
        np.pi / 2 + rng.uniform(-0.6, 0.6, n), rng.uniform(-1.2, 1.2, n),
        rng.uniform(-3.0, 3.0, (n, 2)), rng.uniform(-1.1, 1.1, (n, 2)),
    ])  # fmt: skip
    u1 = rng.uniform(-4.5, 4.5, n)
    sigma, drift, gain = expert.surface.sigma_dynamics(obs[:, :4], obs[:, 4:6])
    st = expert.st_gains
    # a third of the rows with the integral that puts the prediction xi near 0 (the zero
    # set of the implicit solve, |xi| <= h^2 K2) or just outside it
    near = rng.random(n) < 0.3
    thr = dt * dt * gain[near] * st.M2
    xi = rng.normal(0.0, 1.5, near.sum()) * thr
    u1[near] = ((xi - sigma[near]) / dt - drift[near]) / gain[near]
    tau, u1_next = super_twisting_implicit(sigma, drift, gain, u1, dt, st, expert.tau_max)

    fast = expert._fast_implicit
    assert fast is not None
    got_u1 = u1.copy()
    got_tau, got_sigma = np.empty(n), np.empty(n)
    action = np.empty((n, 1), dtype=np.float32)
    implicit_super_twisting_batch(obs, got_u1, *fast, got_tau, got_sigma, action)
    for got, ref in ((got_sigma, sigma), (got_tau, tau), (got_u1, u1_next)):
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(action[:, 0], np.clip(got_tau / expert.tau_max, -1, 1)
                                  .astype(np.float32))  # fmt: skip
    # the run covered the cases: both saturations, the zero set and outside it
    thr = dt * dt * np.maximum(gain * st.M2, 1e-12)
    xi = sigma + dt * (drift + gain * u1)
    inside = np.abs(xi) <= thr
    assert inside.sum() > 100 and (~inside).sum() > 100
    assert (tau == expert.tau_max).any() and (tau == -expert.tau_max).any()
    assert (np.abs(tau) < expert.tau_max).mean() > 0.2
    # and predict takes the compiled pass (float32 observations, the SB3 edge)
    a, s = expert.predict(obs.astype(np.float32), u1[:, None])
    o32 = obs.astype(np.float32).astype(np.float64)
    sg32, dr32, g32 = expert.surface.sigma_dynamics(o32[:, :4], o32[:, 4:6])
    t32, u32 = super_twisting_implicit(sg32, dr32, g32, u1, dt, st, expert.tau_max)
    np.testing.assert_allclose(s[:, 0], u32, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(
        a[:, 0], np.clip(t32 / expert.tau_max, -1, 1), rtol=0, atol=6e-8
    )  # fmt: skip (one float32 ulp of an action <= 1)
