"""The super-twisting output regulator as an expert policy with SB3's ``predict`` protocol.

:class:`SuperTwistingExpert` computes the torque (N m, float64) from the plant state and the
exosystem state with its *own nominal* :class:`~pendubot_env.params.PendubotParams`, and
adapts it to the environment's conventions at the edge: the observation
``(q1, q2, dq1, dq2, w1, w2)`` (float32, extra columns ignored), the normalised action
``torque / tau_max`` in ``[-1, 1]`` and the recurrent ``state`` slot, which carries the
super-twisting integral ``u1`` (shape ``(N, 1)``) and is reset on ``episode_start``. It runs
unchanged inside ``stable_baselines3.common.evaluation.evaluate_policy``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._compiled import implicit_super_twisting_batch
from controllers.gains import PAPER_POLES, SlidingGains, make_gains
from controllers.manifold import PAPER_ALPHA, ZeroOutputManifold, make_manifold
from controllers.super_twisting import (
    SlidingSurface,
    SuperTwistingGains,
    first_order_smc,
    st_explicit_unchecked,
    st_implicit_unchecked,
    super_twisting_explicit_batch,
)
from pendubot_env.params import PendubotParams
from pendubot_env.validation import as_float_array, as_observation, check_positive

__all__ = ["LAWS", "SuperTwistingExpert"]

FloatArray = NDArray[np.float64]

#: Control laws of :class:`SuperTwistingExpert`.
LAWS = ("super_twisting", "first_order")
_DISCRETISATIONS = ("explicit", "implicit")


class SuperTwistingExpert:
    """Super-twisting sliding-mode output regulator (the paper's Section IV) as a policy.

    Parameters
    ----------
    params : PendubotParams, optional
        The controller's nominal model (default: the paper's). Independent of the plant's.
    alpha : float
        Exosystem frequency the manifold is built for, rad/s (default 0.3).
    manifold : {"paper", "constraint", "computed"} or ZeroOutputManifold
        Zero-output manifold (eqs. (21)-(27)); see :mod:`controllers.manifold`.
    manifold_order : int
        Order of the ``"computed"`` polynomial (default 5).
    gains : {"paper", "computed"} or SlidingGains
        Sliding-surface gains (eqs. (36)-(42)); ``"computed"`` places ``poles``.
    poles : sequence of 3 floats
        Poles for ``gains="computed"`` (default (-5, -5, -5)).
    st_gains : SuperTwistingGains
        ``M1``, ``M2`` (default: the paper's -1, -1.5).
    dt : float
        Control period, s (> 0). Must match the environment's (default 0.01).
    tau_max : float
        Torque limit, N m (> 0). Must match the environment's (default 4.0).
    discretisation : {"explicit", "implicit"}
        Super-twisting discretisation (:func:`controllers.super_twisting.super_twisting_explicit`,
        :func:`~controllers.super_twisting.super_twisting_implicit`).
    law : {"super_twisting", "first_order"}
        ``"first_order"`` is ``tau = -K sign(sigma)`` of the paper's ref. [4] on the same
        surface (no integral state; ``u1`` stays 0).
    first_order_gain : float
        ``K`` of the first-order law, N m (default -3.0; negative because ``g4 < 0``).

    Examples
    --------
    >>> import numpy as np
    >>> expert = SuperTwistingExpert(dt=0.001)
    >>> obs = np.array([1.3, 0.2, 0.0, 0.0, 0.0, 1.0], dtype=np.float32)
    >>> action, state = expert.predict(obs)
    >>> action.shape, state.shape
    ((1,), (1, 1))
    """

    def __init__(
        self,
        params: PendubotParams | None = None,
        *,
        alpha: float = PAPER_ALPHA,
        manifold: str | ZeroOutputManifold = "paper",
        manifold_order: int = 5,
        gains: str | SlidingGains = "paper",
        poles: Sequence[float] = PAPER_POLES,
        st_gains: SuperTwistingGains | None = None,
        dt: float = 0.01,
        tau_max: float = 4.0,
        discretisation: str = "explicit",
        law: str = "super_twisting",
        first_order_gain: float = -3.0,
    ) -> None:
        if params is None:
            params = PendubotParams()
        if not isinstance(params, PendubotParams):
            raise TypeError(f"params must be a PendubotParams or None, got {type(params).__name__}")
        self.params = params
        self.alpha = check_positive(alpha, "alpha")
        if isinstance(manifold, ZeroOutputManifold):
            self.manifold = manifold
        else:
            self.manifold = make_manifold(manifold, params, self.alpha, manifold_order)
        if isinstance(gains, SlidingGains):
            self.gains = gains
        else:
            self.gains = make_gains(gains, params, poles)
        self.st_gains = SuperTwistingGains() if st_gains is None else st_gains
        if not isinstance(self.st_gains, SuperTwistingGains):
            raise TypeError(
                f"st_gains must be a SuperTwistingGains, got {type(self.st_gains).__name__}"
            )
        self.surface = SlidingSurface(self.manifold, self.gains)
        self.dt = check_positive(dt, "dt")
        self.tau_max = check_positive(tau_max, "tau_max")
        if discretisation not in _DISCRETISATIONS:
            raise ValueError(
                f"discretisation must be one of {_DISCRETISATIONS}, got {discretisation!r}"
            )
        self.discretisation = discretisation
        if law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {law!r}")
        self.law = law
        k = float(first_order_gain)
        if not math.isfinite(k) or k == 0.0:
            raise ValueError(
                f"first_order_gain must be finite and non-zero, got {first_order_gain}"
            )
        self.first_order_gain = k
        st = law == "super_twisting"
        self._fast = self._explicit_pack() if st and discretisation == "explicit" else None
        self._fast_implicit = self._implicit_pack() if st and discretisation == "implicit" else None

    def _implicit_pack(self) -> tuple[NDArray[np.float64], ...]:
        """The compiled implicit law's arguments: the manifold's three coefficient blocks,
        the model's coefficients and the constants in the order of
        ``IMPLICIT_BATCH_CONSTANTS``."""
        n1 = self.manifold.pi1_coefficients.shape[0]
        stack = self.manifold.coefficient_stack
        g, st = self.gains, self.st_gains
        implicit = (self.manifold.alpha, g.k1, g.k2, g.k3, self.dt, st.M1, st.M2, self.tau_max)
        return (
            *(np.ascontiguousarray(stack[:, i * n1 : (i + 1) * n1]) for i in range(3)),
            np.array(self.manifold.params.coefficients, dtype=np.float64),
            np.array(implicit, dtype=np.float64),
        )

    def _explicit_pack(self) -> tuple[Any, ...]:
        """The compiled explicit law's arguments: two coefficient blocks and the constants
        in the order of ``EXPLICIT_BATCH_CONSTANTS``."""
        n1 = self.manifold.pi1_coefficients.shape[0]
        _, th2, th3, _, _ = self.manifold.params.theta
        g, st = self.gains, self.st_gains
        constants = (
            th2,
            th3,
            self.manifold.alpha,
            g.k1,
            g.k2,
            g.k3,
            self.dt,
            st.M1,
            st.M2,
            self.tau_max,
        )  # the order of EXPLICIT_BATCH_CONSTANTS
        return (
            np.ascontiguousarray(self.manifold.coefficient_stack[:, :n1]),
            np.ascontiguousarray(self.manifold.coefficient_stack[:, n1 : 2 * n1]),
            np.array(constants, dtype=np.float64),
        )

    def __repr__(self) -> str:
        return (
            f"SuperTwistingExpert(manifold={self.manifold.name!r}, gains={self.gains}, "
            f"st_gains={self.st_gains}, dt={self.dt}, tau_max={self.tau_max}, "
            f"discretisation={self.discretisation!r}, law={self.law!r})"
        )

    # ------------------------------------------------------------ physical units
    def control(
        self, x: ArrayLike, w: ArrayLike, u1: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One control sample in physical units.

        Parameters
        ----------
        x : array_like, shape (4,) or (N, 4)
            Plant state ``(q1, q2, dq1, dq2)`` (rad, rad/s).
        w : array_like, shape (2,) or (N, 2)
            Exosystem state.
        u1 : array_like, shape () or (N,)
            Super-twisting integral, N m.

        Returns
        -------
        tau : ndarray, shape (...)
            Saturated torque to hold over the next period, N m.
        u1_next : ndarray, shape (...)
            The integral at the next sample.
        sigma : ndarray, shape (...)
            The sliding variable at this sample (eq. (36)).
        """
        u1 = as_float_array(u1, "u1")
        if self.law == "first_order":
            sigma = self.surface.sigma(x, w)
            tau = first_order_smc(sigma, self.first_order_gain, self.tau_max)
            return tau, np.zeros_like(sigma), sigma
        M1, M2 = self.st_gains.M1, self.st_gains.M2
        if self.discretisation == "explicit":
            sigma = self.surface.sigma(x, w)
            tau, u1n = st_explicit_unchecked(sigma, u1, self.dt, M1, M2, self.tau_max)
            return tau, u1n, sigma
        sigma, a, g = self.surface.sigma_dynamics(x, w)
        tau, u1n = st_implicit_unchecked(sigma, a, g, u1, self.dt, M1, M2, self.tau_max)
        return tau, u1n, sigma

    # ------------------------------------------------------------------- SB3 edge
    def predict(
        self,
        observation: ArrayLike | dict[str, Any],
        state: tuple[NDArray[Any], ...] | NDArray[Any] | None = None,
        episode_start: ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
        """SB3's ``PolicyPredictor.predict``.

        Parameters
        ----------
        observation : array_like, shape (6+,) or (N, 6+)
            ``(q1, q2, dq1, dq2, w1, w2, ...)``; columns beyond the sixth are ignored.
        state : ndarray, shape (N, 1), optional
            The integral ``u1`` (N m) returned by the previous call; ``None`` means zeros.
            A 1-tuple holding that array (SB3's recurrent convention) is also accepted.
        episode_start : array_like of bool, shape (N,), optional
            Rows where a new episode starts: their ``u1`` is reset to 0 before acting.
        deterministic : bool
            Ignored (the policy is deterministic).

        Returns
        -------
        action : ndarray, float32, shape (N, 1) (or (1,) for an unbatched observation)
            ``torque / tau_max``, in [-1, 1].
        state : ndarray, float64, shape (N, 1)
            ``u1`` for the next call.
        """
        del deterministic
        obs, unbatched = as_observation(observation)
        n = obs.shape[0]
        u1 = self._state_arg(state, n)
        if n == 0:  # an empty batch: nothing to act on (the compiled pass needs rows)
            return np.zeros((0, 1), dtype=np.float32), np.zeros((0, 1))
        if episode_start is not None:
            es = np.asarray(episode_start)
            if es.size != n:
                raise ValueError(f"episode_start must have {n} entries, got shape {es.shape}")
            u1[es.reshape(n).astype(bool)] = 0.0
        compiled = isinstance(observation, np.ndarray) and observation.dtype in (
            np.float32,
            np.float64,
        )
        if compiled and self._fast_implicit is not None:
            # the implicit super-twisting law: one compiled pass over the batch
            action = np.empty((n, 1), dtype=np.float32)
            scratch = np.empty((2, n))  # the torques and sliding variables, not returned
            fast: tuple[Any, ...] = self._fast_implicit
            implicit_super_twisting_batch(  # type: ignore[call-arg]
                np.ascontiguousarray(np.asarray(observation).reshape(n, -1)), u1,
                *fast, scratch[0], scratch[1], action,
            )  # fmt: skip
            new_state = u1.reshape(n, 1)
        elif compiled and self._fast is not None:
            # the default law (explicit super-twisting): one compiled pass over the batch
            action = np.empty((n, 1), dtype=np.float32)
            super_twisting_explicit_batch(  # type: ignore[call-arg]
                np.ascontiguousarray(np.asarray(observation).reshape(n, -1)),
                u1, *self._fast, action,
            )  # fmt: skip
            new_state = u1.reshape(n, 1)
        else:
            tau, u1_next, _ = self.control(obs[:, :4], obs[:, 4:6], u1)
            action = np.clip(tau / self.tau_max, -1.0, 1.0).astype(np.float32).reshape(n, 1)
            new_state = np.asarray(u1_next, dtype=np.float64).reshape(n, 1)
        if unbatched:
            return action.reshape(1), new_state
        return action, new_state

    def initial_state(self, n_envs: int = 1) -> NDArray[np.float64]:
        """Zeros of shape ``(n_envs, 1)``: the integral at the start of an episode."""
        return np.zeros((int(n_envs), 1))

    @staticmethod
    def _state_arg(state: Any, n: int) -> FloatArray:
        if state is None:
            return np.zeros(n)
        if isinstance(state, tuple):
            if len(state) != 1:
                raise ValueError(f"state tuple must hold one array (u1), got {len(state)}")
            state = state[0]
        u1 = as_float_array(state, "state")
        if u1.size != n or (u1.ndim == 2 and u1.shape[1] != 1) or u1.ndim > 2:
            raise ValueError(f"state must have shape ({n}, 1), got {u1.shape}")
        return np.array(u1.reshape(n), dtype=np.float64, copy=True)
