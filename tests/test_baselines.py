"""Contracts of the classical baselines (controllers.baselines), checked against the model."""

from __future__ import annotations

import numpy as np
import pytest

from agents.evaluation.batch_rollout import batched_closed_loop
from controllers.baselines import BlockControl, LinearRegulator, NonlinearRegulator, ZeroTorque
from controllers.linear_regulator import design_linear_regulator, linear_regulator_torque
from controllers.manifold import regulator_residual
from pendubot_env.exosystem import exo_propagate
from pendubot_env.integrators import rk4_step
from pendubot_env.model import forward_dynamics
from pendubot_env.params import PendubotParams

PAPER_X0 = np.array([[1.3, 0.2, 0.0, 0.0]])
PAPER_W0 = np.array([[0.0, 1.0]])


def _unit_circle(n: int, seed: int = 0) -> np.ndarray:
    ph = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, n)
    return np.stack([np.sin(ph), np.cos(ph)], axis=-1)


def test_nonlinear_regulator_keeps_the_model_on_its_manifold() -> None:
    """On x = x_ss(w) with tau = c(w), the model's derivative equals d/dt x_ss(w(t)).

    The derivative along the exosystem is a central difference (h = 1e-4 s, error ~1e-9).
    dq1, dq2 and ddq2 must match to 1e-8 (ddq2 is what c(w) is solved for); ddq1 carries the
    residual of eq. (23) of the approximate manifold, so it is bounded by that residual
    (largest on the unit circle, plus the difference error).
    """
    reg = NonlinearRegulator()
    w = _unit_circle(32)
    x_ss, c = reg.steady_state(w)
    h = 1e-4
    xp, _ = reg.steady_state(exo_propagate(w, reg.alpha, h))
    xm, _ = reg.steady_state(exo_propagate(w, reg.alpha, -h))
    along = (xp - xm) / (2 * h)
    f = forward_dynamics(x_ss, c, reg.params)
    err = np.abs(f - along)
    assert err[:, [0, 1, 3]].max() < 1e-8
    residual = np.abs(regulator_residual(reg.manifold, w)[:, 2]).max()
    assert err[:, 2].max() <= residual + 1e-8
    # on the manifold the feedback term vanishes: the torque is c(w)
    np.testing.assert_allclose(reg.torque(x_ss, w), c, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_nonlinear_regulator_feedback_sign_is_stabilising() -> None:
    """With the LQR feedback the closed loop converges to the manifold from the paper's case:
    median tail RMS error below 1e-3 rad at dt = 0.01. A wrong sign of K or c(w) makes it fall.

    The median is over 21 starts within 1e-9 rad of the paper's: this closed loop amplifies a
    1e-14 perturbation about 1000x per second over its first seconds, and the excursion near
    t = 11 s that follows sets the tail RMS, so one start measures the rounding of the last
    bits (3.2e-4 to 1.07e-3 over these starts, median 5.6e-4; what is left comes from the
    sampling and the manifold's approximation)."""
    n = 21
    x0 = np.tile(PAPER_X0, (n, 1))
    x0[:, 1] += np.linspace(-1e-9, 1e-9, n)
    out = batched_closed_loop(
        NonlinearRegulator(), x0, np.tile(PAPER_W0, (n, 1)), duration=15.0, tail=5.0
    )
    assert not out.terminated.any()
    assert np.median(out.rms_error_tail) < 1e-3


def test_block_control_gives_exponential_decay_of_sigma() -> None:
    """d sigma/dt = -rate * sigma on the nominal model (eq. (37) with the block-control law).

    sigma(t) is evaluated along the model (RK4 with the torque held, exact exosystem) at
    t = 0, h, 2h with h = 1e-5 s; the second-order difference is good to a relative 1e-7
    here (seen 4e-8), so rel = 1e-6; a wrong sign or factor in the law is an O(1) error.
    """
    ctrl = BlockControl(rate=3.0)
    rng = np.random.default_rng(1)
    for _ in range(10):
        x = np.array([np.pi / 2, 0.0, 0.0, 0.0]) + rng.uniform(-0.2, 0.2, 4)
        w = _unit_circle(1, int(rng.integers(1000)))[0]
        tau = float(ctrl.torque(x[None], w[None])[0])
        h = 1e-5
        sigma0 = float(ctrl.surface.sigma(x, w))
        s = [sigma0]
        for k in (1, 2):
            xs = rk4_step(x, tau, k * h, ctrl.params)
            ws = exo_propagate(w, ctrl.alpha, k * h)
            s.append(float(ctrl.surface.sigma(xs, ws)))
        # one-sided second-order difference (the integrator does not step backwards)
        dsigma = (-3.0 * s[0] + 4.0 * s[1] - s[2]) / (2 * h)
        assert dsigma == pytest.approx(-3.0 * sigma0, rel=1e-6, abs=1e-6)


def test_block_control_tracks_and_its_error_scales_with_dt() -> None:
    """The continuous law with sampled torque leaves an error ~ dt / rate: halving dt must
    roughly halve the tail RMS error (ratio between 1.6 and 2.4), and at dt = 0.01 it is
    below 0.02 rad (measured 6.3e-3)."""
    rms = []
    for dt in (0.01, 0.005):
        out = batched_closed_loop(BlockControl(), PAPER_X0, PAPER_W0, duration=15.0, dt=dt)
        assert not out.terminated[0]
        rms.append(out.rms_error_tail[0])
    assert rms[0] < 0.02
    assert 1.6 < rms[0] / rms[1] < 2.4


def test_block_control_on_z4_alone_is_unstable() -> None:
    """The paper's Section IV-B: with sigma = z4 the zero dynamics are unstable, so the plant
    leaves the admissible region from the paper's initial condition."""
    out = batched_closed_loop(BlockControl(surface="z4"), PAPER_X0, PAPER_W0, duration=20.0)
    assert out.terminated[0]


def test_linear_regulator_matches_its_design_and_tracks() -> None:
    ctrl = LinearRegulator()
    design = design_linear_regulator(ctrl.params, ctrl.alpha)
    rng = np.random.default_rng(2)
    x = np.array([np.pi / 2, 0, 0, 0]) + rng.uniform(-0.05, 0.05, (8, 4))
    w = _unit_circle(8, 3)
    np.testing.assert_allclose(ctrl.torque(x, w), linear_regulator_torque(x, w, design))
    out = batched_closed_loop(ctrl, PAPER_X0, PAPER_W0, duration=20.0)
    assert not out.terminated[0]
    assert out.rms_error_tail[0] < 0.05  # the suite's success threshold (measured 0.019)


def test_zero_torque_falls() -> None:
    out = batched_closed_loop(ZeroTorque(), PAPER_X0, PAPER_W0, duration=5.0)
    assert out.terminated[0]
    assert np.all(out.torque == 0.0)


@pytest.mark.parametrize(
    "ctrl", [LinearRegulator(), NonlinearRegulator(), BlockControl(), ZeroTorque()],
    ids=lambda c: type(c).__name__,
)  # fmt: skip
def test_predict_protocol(ctrl: object) -> None:
    obs = np.array([[1.3, 0.2, 0.0, 0.0, 0.0, 1.0], [1.6, -0.1, 0.1, 0.0, 1.0, 0.0]], np.float32)
    action, state = ctrl.predict(obs)  # type: ignore[attr-defined]
    assert action.shape == (2, 1) and action.dtype == np.float32
    assert np.all(np.abs(action) <= 1.0)
    assert state is None
    single, _ = ctrl.predict(obs[1])  # type: ignore[attr-defined]
    assert single.shape == (1,)
    assert single[0] == action[1, 0]
    # saturation: the torque never exceeds tau_max
    tau = ctrl.control(obs[:, :4] * 3, obs[:, 4:6])  # type: ignore[attr-defined]
    assert np.all(np.abs(tau) <= ctrl.tau_max)  # type: ignore[attr-defined]


def test_bad_input() -> None:
    ctrl = NonlinearRegulator()
    with pytest.raises(ValueError, match="observation"):
        ctrl.predict(np.zeros(5))
    with pytest.raises(ValueError, match="observation"):
        ctrl.predict(np.full(6, np.nan))
    with pytest.raises(TypeError, match="observation"):
        ctrl.predict({"obs": np.zeros(6)})
    with pytest.raises(ValueError, match="batch size"):
        ctrl.control(np.zeros((3, 4)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="tau_max"):
        LinearRegulator(tau_max=0.0)
    with pytest.raises(ValueError, match="alpha"):
        NonlinearRegulator(alpha=-1.0)
    with pytest.raises(ValueError, match="surface"):
        BlockControl(surface="z1")
    with pytest.raises(ValueError, match="rate"):
        BlockControl(rate=0.0)
    with pytest.raises(TypeError, match="params"):
        ZeroTorque(params={"m1": 1.0})  # type: ignore[arg-type]


def test_nominal_model_is_the_controllers_own() -> None:
    """A controller built for other parameters computes another torque (the plant's
    parameters never leak into it)."""
    x = np.array([[1.4, 0.1, 0.0, 0.0]])
    w = np.array([[0.0, 1.0]])
    a = NonlinearRegulator().control(x, w)
    b = NonlinearRegulator(PendubotParams().scaled(m2=1.2)).control(x, w)
    assert abs(float(a[0]) - float(b[0])) > 1e-3


@pytest.mark.parametrize(
    "ctrl", [LinearRegulator(), NonlinearRegulator(), BlockControl(), ZeroTorque()],
    ids=lambda c: type(c).__name__,
)  # fmt: skip
def test_predict_is_the_saturated_control_law(ctrl: object) -> None:
    """``predict`` (which checks the observation once and applies the law) gives, to the bit,
    ``clip(control(x, w) / tau_max, -1, 1)`` in float32, on float32 and float64 observations,
    some of them saturating."""
    rng = np.random.default_rng(4)
    obs = np.c_[rng.uniform(0.3, 2.8, 50), rng.uniform(-1.3, 1.3, 50), rng.uniform(-3, 3, (50, 2)),
                rng.uniform(-1, 1, (50, 2))]  # fmt: skip
    for o in (obs, obs.astype(np.float32)):
        action, _ = ctrl.predict(o)  # type: ignore[attr-defined]
        o64 = o.astype(np.float64)
        tau = ctrl.control(o64[:, :4], o64[:, 4:6])  # type: ignore[attr-defined]
        want = np.clip(tau / ctrl.tau_max, -1.0, 1.0).astype(np.float32).reshape(-1, 1)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(action, want)
    assert isinstance(ctrl, ZeroTorque) or np.any(np.abs(want) == 1.0)  # saturation reached
