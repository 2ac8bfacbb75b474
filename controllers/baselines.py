r"""Classical baselines for the comparison with the super-twisting expert.

Every baseline is a *stateless* torque law ``tau = k(x, w)`` in N m, computed in float64 from
the plant state ``x = (q1, q2, dq1, dq2)`` and the exosystem state ``w = (w1, w2)`` with the
controller's own nominal :class:`~pendubot_env.params.PendubotParams`, saturated at
``tau_max``, and exposed through SB3's ``predict`` protocol by :class:`TorqueLawPolicy` (the
same edge as :class:`controllers.policy.SuperTwistingExpert`):

* :class:`LinearRegulator`: the classical linear output regulator (Francis equations on the
  Jacobian linearisation at upright, LQR feedback); :mod:`controllers.linear_regulator`.
* :class:`NonlinearRegulator`: the "classical regulator theory" solution the paper sets its
  design against (its refs. [4], Isidori-Byrnes): the package's solution ``pi(w)`` of the
  nonlinear regulator equations (21)-(24), the steady-state input that keeps the plant on it,
  and the same LQR feedback,

  .. math::
      \tau = c(w) - K\,(x - x_{ss}(w)),\qquad
      c(w) = \frac{L_s \pi'_4(w) - f_4(\pi'(w))}{g_4(\pi'_2(w))}.

* :class:`BlockControl`: the paper's block-control linearisation *without* the sliding mode
  (Section IV-B/C): the same sliding variable ``sigma`` (eq. (36)) driven to zero by the
  continuous law ``tau = g4^{-1} (-a - lambda sigma)`` (``d sigma/dt = a + g4 tau``, eq. (37)),
  so that ``d sigma/dt = -lambda sigma`` on the nominal model. With ``surface="z4"`` it is the
  paper's first attempt, ``sigma = z4`` (eq. (31)), whose zero dynamics the paper shows to be
  unstable; kept to let users see why the paper adds ``k1 z1 + k3 z3``.
* :class:`ZeroTorque`: ``tau = 0``, the open-loop reference.

The first-order sliding-mode regulator is
``SuperTwistingExpert(law="first_order")`` (:mod:`controllers.policy`).
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.gains import PAPER_POLES, SlidingGains, make_gains
from controllers.linear_regulator import (
    DEFAULT_LQR_WEIGHTS,
    design_linear_regulator,
    linear_regulator_torque,
    lqr_gain,
)
from controllers.manifold import PAPER_ALPHA, ZeroOutputManifold, make_manifold
from controllers.regular_form import from_regular, regular_drift_unchecked
from controllers.super_twisting import SlidingSurface
from pendubot_env.params import PendubotParams
from pendubot_env.validation import as_observation, as_state, as_state_and_exo, check_positive

__all__ = [
    "BlockControl",
    "LinearRegulator",
    "NonlinearRegulator",
    "TorqueLawPolicy",
    "ZeroTorque",
]

FloatArray = NDArray[np.float64]
LqrWeights = tuple[tuple[float, float, float, float], float]

_UPRIGHT = np.array([np.pi / 2, 0.0, 0.0, 0.0])


def _params_arg(params: PendubotParams | None) -> PendubotParams:
    if params is None:
        return PendubotParams()
    if not isinstance(params, PendubotParams):
        raise TypeError(f"params must be a PendubotParams or None, got {type(params).__name__}")
    return params


def _manifold_arg(
    manifold: str | ZeroOutputManifold, params: PendubotParams, alpha: float, order: int
) -> ZeroOutputManifold:
    if isinstance(manifold, ZeroOutputManifold):
        return manifold
    return make_manifold(manifold, params, alpha, order)


class TorqueLawPolicy(abc.ABC):
    """A stateless torque law ``tau = k(x, w)`` with SB3's ``predict`` at the edge.

    Subclasses implement :meth:`torque` (unsaturated, N m); :meth:`control` saturates it at
    ``tau_max`` and :meth:`predict` maps observations ``(q1, q2, dq1, dq2, w1, w2)`` to the
    normalised action ``tau / tau_max`` in ``[-1, 1]``.

    Parameters
    ----------
    params : PendubotParams, optional
        The controller's nominal model (default: the paper's), independent of the plant's.
    tau_max : float
        Torque limit, N m (> 0); must match the environment's (default 4.0).
    """

    #: Short name used in tables.
    name: str = "torque-law"

    def __init__(self, params: PendubotParams | None = None, *, tau_max: float = 4.0) -> None:
        self.params = _params_arg(params)
        self.tau_max = check_positive(tau_max, "tau_max")

    @abc.abstractmethod
    def torque(self, x: FloatArray, w: FloatArray) -> FloatArray:
        """Unsaturated torque (N m) for validated float64 ``x (..., 4)`` and ``w (..., 2)``."""

    def control(self, x: ArrayLike, w: ArrayLike) -> FloatArray:
        """Saturated torque, N m.

        Parameters
        ----------
        x : array_like, shape (4,) or (N, 4)
            Plant state ``(q1, q2, dq1, dq2)`` in (rad, rad, rad/s, rad/s).
        w : array_like, shape (2,) or (N, 2)
            Exosystem state; the reference is ``w2``.

        Returns
        -------
        ndarray, shape (...)
            ``clip(k(x, w), -tau_max, tau_max)``.
        """
        xa, wa = as_state_and_exo(x, w)
        return np.clip(self.torque(xa, wa), -self.tau_max, self.tau_max)

    def predict(
        self,
        observation: ArrayLike | dict[str, Any],
        state: Any = None,
        episode_start: ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """SB3's ``PolicyPredictor.predict`` (stateless: ``state`` is returned unchanged).

        Parameters
        ----------
        observation : array_like, shape (6+,) or (N, 6+)
            ``(q1, q2, dq1, dq2, w1, w2, ...)``; columns beyond the sixth are ignored.
        state, episode_start, deterministic
            Ignored (no internal state, deterministic).

        Returns
        -------
        action : ndarray, float32, shape (N, 1) (or (1,) for an unbatched observation)
            ``tau / tau_max``, in [-1, 1].
        state
            The ``state`` argument, unchanged.
        """
        del episode_start, deterministic
        # finite float64 of shape (N, 6+): what control() would check of x and w holds
        obs, unbatched = as_observation(observation)
        tau = np.clip(self.torque(obs[:, :4], obs[:, 4:6]), -self.tau_max, self.tau_max)
        action = np.clip(tau / self.tau_max, -1.0, 1.0).astype(np.float32).reshape(-1, 1)
        return (action.reshape(1) if unbatched else action), state

    def __repr__(self) -> str:
        return f"{type(self).__name__}(tau_max={self.tau_max})"


class ZeroTorque(TorqueLawPolicy):
    """``tau = 0``: the unactuated plant, the floor of every comparison."""

    name = "zero"

    def torque(self, x: FloatArray, w: FloatArray) -> FloatArray:
        return np.zeros(np.broadcast_shapes(x.shape[:-1], w.shape[:-1]))


class LinearRegulator(TorqueLawPolicy):
    r"""Classical linear output regulator: ``tau = Gamma w - K (x - x_eq - Pi w)``.

    ``Pi``, ``Gamma`` solve the Francis equations on the Jacobian linearisation at upright
    (:func:`controllers.linear_regulator.solve_francis`, the linear case of eq. (7)); ``K`` is
    the LQR gain for ``weights`` (:data:`controllers.linear_regulator.DEFAULT_LQR_WEIGHTS`).

    Parameters
    ----------
    params : PendubotParams, optional
        Nominal model.
    alpha : float
        Exosystem frequency, rad/s (> 0; default 0.3).
    tau_max : float
        Torque limit, N m.
    weights : ((q1, q2, dq1, dq2), R)
        LQR weights.
    """

    name = "linear-regulator"

    def __init__(
        self,
        params: PendubotParams | None = None,
        *,
        alpha: float = PAPER_ALPHA,
        tau_max: float = 4.0,
        weights: LqrWeights = DEFAULT_LQR_WEIGHTS,
    ) -> None:
        super().__init__(params, tau_max=tau_max)
        self.alpha = check_positive(alpha, "alpha")
        self.design = design_linear_regulator(self.params, self.alpha, weights)

    def torque(self, x: FloatArray, w: FloatArray) -> FloatArray:
        return np.asarray(linear_regulator_torque(x, w, self.design), dtype=np.float64)


class NonlinearRegulator(TorqueLawPolicy):
    r"""Nonlinear state-feedback output regulator (classical regulator theory).

    .. math::
        \tau = c(w) - K\,\bigl(x - x_{ss}(w)\bigr)

    with ``x_ss(w)`` the zero-output manifold ``pi'(w)`` (eqs. (21)-(24)) mapped back from
    regular coordinates, ``c(w) = (L_s pi'_4 - f_4(pi'))/g_4(pi'_2)`` the input that keeps the
    nominal plant on it (the fourth regulator equation, eq. (7) of the paper) and ``K`` the LQR
    gain at upright.

    Parameters
    ----------
    params : PendubotParams, optional
        Nominal model.
    alpha : float
        Exosystem frequency, rad/s (> 0; default 0.3).
    manifold : {"computed", "paper", "constraint"} or ZeroOutputManifold
        The solution of the regulator equations (default: the package's order-5 solution).
    manifold_order : int
        Order of the ``"computed"`` manifold.
    tau_max : float
        Torque limit, N m.
    weights : ((q1, q2, dq1, dq2), R)
        LQR weights (the same as :class:`LinearRegulator`'s by default).

    Notes
    -----
    Unlike the sliding-mode design, this law needs the full steady-state input ``c(w)``, and it
    is exact only on the nominal model; it is the comparison the paper's introduction makes.
    """

    name = "nonlinear-regulator"

    def __init__(
        self,
        params: PendubotParams | None = None,
        *,
        alpha: float = PAPER_ALPHA,
        manifold: str | ZeroOutputManifold = "computed",
        manifold_order: int = 5,
        tau_max: float = 4.0,
        weights: LqrWeights = DEFAULT_LQR_WEIGHTS,
    ) -> None:
        super().__init__(params, tau_max=tau_max)
        self.alpha = check_positive(alpha, "alpha")
        self.manifold = _manifold_arg(manifold, self.params, self.alpha, manifold_order)
        self.K = lqr_gain(self.params, weights)

    def steady_state(self, w: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``x_ss(w)`` (shape (..., 4), rad and rad/s) and ``c(w)`` (shape (...), N m)."""
        wa = as_state(w, "w", size=2)
        pi, dpi = self.manifold.evaluate_unchecked(wa)
        f, g = regular_drift_unchecked(pi, self.params)
        c = (dpi[..., 3] - f[..., 3]) / g
        return from_regular(pi, self.params), c

    def torque(self, x: FloatArray, w: FloatArray) -> FloatArray:
        x_ss, c = self.steady_state(w)
        return np.asarray(c - (x - x_ss) @ self.K, dtype=np.float64)


class BlockControl(TorqueLawPolicy):
    r"""Block-control linearisation without sliding mode (Section IV-B/C).

    .. math::
        \tau = g_4^{-1}\,(-a - \lambda\,\sigma), \qquad
        \dot\sigma = a + g_4 \tau \;\Rightarrow\; \dot\sigma = -\lambda\,\sigma

    on the nominal model, with ``sigma`` of eq. (36) (``surface="sigma"``) or ``sigma = z4``
    of eq. (31) (``surface="z4"``, the paper's first design, whose zero dynamics are unstable).

    Parameters
    ----------
    params : PendubotParams, optional
        Nominal model.
    alpha : float
        Exosystem frequency, rad/s (> 0; default 0.3).
    manifold : {"computed", "paper", "constraint"} or ZeroOutputManifold
        Zero-output manifold (default the package's order-5 solution, as the expert's).
    manifold_order : int
    gains : {"paper", "computed"} or SlidingGains
        ``k1, k2, k3`` of eq. (36) (default the paper's).
    poles : sequence of 3 floats
        Poles for ``gains="computed"``.
    rate : float
        ``lambda``, the decay rate of ``sigma``, 1/s (> 0; default 5, the paper's pole).
    surface : {"sigma", "z4"}
    tau_max : float
        Torque limit, N m.
    """

    name = "block-control"
    SURFACES = ("sigma", "z4")

    def __init__(
        self,
        params: PendubotParams | None = None,
        *,
        alpha: float = PAPER_ALPHA,
        manifold: str | ZeroOutputManifold = "computed",
        manifold_order: int = 5,
        gains: str | SlidingGains = "paper",
        poles: Sequence[float] = PAPER_POLES,
        rate: float = 5.0,
        surface: str = "sigma",
        tau_max: float = 4.0,
    ) -> None:
        super().__init__(params, tau_max=tau_max)
        self.alpha = check_positive(alpha, "alpha")
        mf = _manifold_arg(manifold, self.params, self.alpha, manifold_order)
        sg = gains if isinstance(gains, SlidingGains) else make_gains(gains, self.params, poles)
        if surface not in self.SURFACES:
            raise ValueError(f"surface must be one of {self.SURFACES}, got {surface!r}")
        self.surface_name = surface
        if surface == "z4":
            sg = SlidingGains(k1=0.0, k2=sg.k2, k3=0.0)
        self.surface = SlidingSurface(mf, sg)
        self.rate = check_positive(rate, "rate")

    def torque(self, x: FloatArray, w: FloatArray) -> FloatArray:
        sigma, a, g = self.surface.sigma_dynamics(x, w)
        return np.asarray((-a - self.rate * sigma) / g, dtype=np.float64)

    def __repr__(self) -> str:
        return (
            f"BlockControl(surface={self.surface_name!r}, rate={self.rate}, "
            f"gains={self.surface.gains}, tau_max={self.tau_max})"
        )
