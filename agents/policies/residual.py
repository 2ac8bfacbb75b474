"""Residual RL over the super-twisting expert: a learned, bounded correction of its torque.

At every control period the torque applied is

.. math::
    \\tau = \\operatorname{clip}(\\tau_e + b\\,a,\\; -\\tau_{max},\\; \\tau_{max}),
    \\qquad a \\in [-1, 1],

where ``tau_e`` is the torque of the package's expert (``make_policy("expert")``: computed
manifold, the paper's gains, implicit super-twisting, the *nominal* model, told the
exosystem's frequency as every regulator is), ``a`` the RL policy's action and ``b`` the
bound in N m (:data:`DEFAULT_BOUND`, validated by :func:`check_bound`). With a *surface
gate* ``sigma_0`` (:func:`surface_gate`) the bound is ``b g(sigma)``, where ``sigma`` is the
expert's sliding variable: ``g = 0`` within ``|sigma| <= sigma_0`` (on the sliding surface,
where the expert is exact for its model, it acts alone) rising to 1 at ``|sigma| = 2 sigma_0``
(the reaching phase, where every fall of the expert on suite v1 happens).

* The expert keeps its own state (the super-twisting integral ``u1``) per row, reset when an
  episode starts, and advances it exactly as it does alone: its state does not depend on the
  correction.
* The RL policy sees the env's observation and the expert's action ``tau_e / tau_max``
  (:data:`RESIDUAL_FEATURES`): ``tau_e`` depends on ``u1``, which is not in the observation,
  so the policy could not compute it; and the correction the task needs is relative to what
  the expert does (a falling start saturates it).
* The policy's mean is zero at the start
  (:func:`~agents.rl.residual_env.zero_init_residual` zeroes its last layer), so the
  untrained residual agent *is* the expert, bit for bit (tested).

:class:`~agents.rl.residual_env.ResidualVecEnv` is the training side (an SB3
``VecEnvWrapper`` over the batched envs), :class:`ResidualPolicy` the predicting side (SB3's
``predict``, the expert's ``u1`` threaded through ``state`` as the expert does);
:func:`agents.policies.sb3_models.load_agent` returns a :class:`ResidualPolicy` for a file
whose ``pendubot.json`` holds a ``"residual"`` record.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from agents.policies.base import Policy, predict_on_rows, scatter_rows
from agents.policies.classical import CONTROLLERS
from pendubot_env.env import OBS_HIGH, OBS_LOW
from pendubot_env.params import PendubotParams
from pendubot_env.validation import check_positive

__all__ = [
    "DEFAULT_BOUND",
    "EXPERT_NAME",
    "RESIDUAL_FEATURES",
    "TRAIN_RANDOMIZATION",
    "ExpertBank",
    "ResidualPolicy",
    "augment_observation",
    "check_bound",
    "check_gate",
    "combine_actions",
    "residual_metadata",
    "residual_observation_space",
    "surface_gate",
]

FloatArray = NDArray[np.float64]


#: Default bound of the correction, N m: an eighth of the motor's 4 N m (docs/rl.md,
#: "Residual RL over the expert", for the reasons).
DEFAULT_BOUND = 0.5


#: The policy name (:func:`agents.policies.registry.make_policy`) of the expert under the residual.
EXPERT_NAME = "expert"


#: What the RL policy sees after the env's six observations.
RESIDUAL_FEATURES = ("expert_action",)


#: The randomisation of ``pendubot train --residual``: keyword arguments of
#: :class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv`. The plant ranges cover suite v1's
#: perturbed plants (masses +-20 %, inertias +50 %, lc2 +10 %, friction 0.01 N m s) with a
#: margin; the reference ranges cover its reference variations (alpha 0.15-0.6 rad/s,
#: amplitude 0.5-1.3 rad).
TRAIN_RANDOMIZATION: dict[str, Any] = {
    "scale_ranges": {"m1": (0.75, 1.25), "m2": (0.75, 1.25), "I1": (0.8, 1.6),
                     "I2": (0.8, 1.6), "lc2": (0.9, 1.15)},
    "value_ranges": {"mu1": (0.0, 0.015), "mu2": (0.0, 0.015)},
    "alpha": (0.15, 0.6),
    "amplitude": (0.5, 1.3),
}  # fmt: skip


def check_bound(bound: Any, tau_max: float = 4.0) -> float:
    """The residual's bound in N m, checked: a finite number in (0, ``tau_max``].

    Raises
    ------
    TypeError
        Not a real number (a bool is not one).
    ValueError
        Not finite, not positive, or above the torque limit (a correction larger than the
        motor's range could replace the expert instead of correcting it).
    """
    if isinstance(bound, bool) or not isinstance(bound, int | float | np.integer | np.floating):
        raise TypeError(f"residual bound must be a number (N m), got {bound!r}")
    b = float(bound)
    if not math.isfinite(b) or b <= 0.0:
        raise ValueError(f"residual bound must be a finite number > 0 N m, got {bound!r}")
    if b > tau_max:
        raise ValueError(f"residual bound must be <= tau_max = {tau_max:g} N m, got {b:g}")
    return b


def check_gate(gate: Any) -> float | None:
    """The surface gate ``sigma_0`` checked: ``None`` (no gate) or a finite number > 0."""
    if gate is None:
        return None
    if isinstance(gate, bool) or not isinstance(gate, int | float | np.integer | np.floating):
        raise TypeError(f"residual gate must be a number or None, got {gate!r}")
    g = float(gate)
    if not math.isfinite(g) or g <= 0.0:
        raise ValueError(f"residual gate must be a finite number > 0, got {gate!r}")
    return g


def surface_gate(sigma: Any, sigma0: float | None) -> FloatArray:
    """``clip(|sigma| / sigma0 - 1, 0, 1)``: 0 on the band ``|sigma| <= sigma0`` around the
    sliding surface, 1 beyond ``2 sigma0``; all ones without a gate (``sigma0`` None)."""
    s = np.abs(np.asarray(sigma, dtype=np.float64))
    if sigma0 is None:
        return np.ones_like(s)
    return np.clip(s / sigma0 - 1.0, 0.0, 1.0)


def residual_observation_space() -> spaces.Box:
    """The RL policy's observation: the env's six and the expert's action in [-1, 1]."""
    low = np.concatenate([OBS_LOW, np.full(len(RESIDUAL_FEATURES), -1.0, np.float32)])
    high = np.concatenate([OBS_HIGH, np.full(len(RESIDUAL_FEATURES), 1.0, np.float32)])
    return spaces.Box(low, high, dtype=np.float32)


def residual_metadata(bound: float, gate: float | None = None) -> dict[str, Any]:
    """The ``"residual"`` record of ``pendubot.json`` (what loading needs, no flag)."""
    return {
        "bound": float(bound),
        "gate": check_gate(gate),
        "expert": EXPERT_NAME,
        "features": list(RESIDUAL_FEATURES),
    }


def _make_expert(alpha: float, dt: float, tau_max: float) -> Policy:
    """The nominal expert, as ``make_policy(EXPERT_NAME, ...)`` builds it."""
    alpha, dt, tau_max = (
        check_positive(v, n) for v, n in ((alpha, "alpha"), (dt, "dt"), (tau_max, "tau_max"))
    )
    return CONTROLLERS[EXPERT_NAME][1](PendubotParams(), alpha, dt, tau_max)


class ExpertBank:
    """The expert for each exosystem frequency met, acting on rows grouped by frequency.

    Parameters
    ----------
    dt, tau_max : float
        The env's control period (s) and torque limit (N m).
    factory : callable, optional
        ``(alpha, dt, tau_max) -> policy`` (default: :data:`EXPERT_NAME` of
        :func:`agents.policies.registry.make_policy`, the nominal model).
    """

    def __init__(
        self,
        dt: float,
        tau_max: float,
        factory: Callable[[float, float, float], Policy] | None = None,
    ) -> None:
        self.dt, self.tau_max = float(dt), float(tau_max)
        self.factory = factory or _make_expert
        self._experts: dict[float, Policy] = {}

    def expert(self, alpha: float) -> Policy:
        """The expert designed for ``alpha`` (built on first use, kept while in use)."""
        a = float(alpha)
        if a not in self._experts:
            self._experts[a] = self.factory(a, self.dt, self.tau_max)
        return self._experts[a]

    def retain(self, alphas: NDArray[np.float64]) -> None:
        """Forget the experts of frequencies no longer in ``alphas``."""
        keep = {float(a) for a in np.unique(alphas)}
        self._experts = {a: e for a, e in self._experts.items() if a in keep}

    def by_frequency(self, alphas: FloatArray) -> Iterator[tuple[Policy, slice | NDArray[np.intp]]]:
        """``(expert, rows)`` for each frequency in ``alphas`` (N,): the expert designed for
        it and the rows that have it (``slice(None)`` when all do, so that a batch of one
        frequency is passed whole)."""
        n = len(alphas)
        for a in np.unique(alphas):
            rows = np.flatnonzero(alphas == a)
            yield self.expert(float(a)), (slice(None) if rows.size == n else rows)

    def act(
        self,
        obs: NDArray[np.float32],
        u1: FloatArray,
        alphas: FloatArray,
        gate: float | None = None,
    ) -> tuple[NDArray[np.float32], FloatArray, FloatArray]:
        """The experts' actions ``tau_e / tau_max`` (N,), next integrals (N,) and the surface
        gates (N,; :func:`surface_gate`, ones without ``gate``) for ``obs`` (N, 6) and the
        integrals ``u1`` (N,), row ``i`` by the expert for ``alphas[i]``."""
        n = obs.shape[0]
        action = np.empty(n, dtype=np.float32)
        u1_next = np.empty(n)
        gates = np.ones(n)
        for expert, sel in self.by_frequency(alphas):
            act, state = expert.predict(obs[sel], u1[sel].reshape(-1, 1))
            action[sel] = np.asarray(act).reshape(-1)
            u1_next[sel] = np.asarray(state).reshape(-1)
            if gate is not None:
                gates[sel] = surface_gate(_sigma(expert, obs[sel]), gate)
        return action, u1_next, gates


def _sigma(expert: Any, obs: NDArray[Any]) -> FloatArray:
    """The expert's sliding variable at ``obs`` (N, 6), on the float64 of what it saw."""
    if isinstance(expert, _ExpertsOnRows):
        return expert.sigma(obs)
    o = np.asarray(obs, dtype=np.float64)
    return np.asarray(expert.surface.sigma(o[:, :4], o[:, 4:6]), dtype=np.float64)


class _ExpertsOnRows:
    """Experts acting on disjoint rows of one batch, with the expert's own ``(N, 1)`` state
    (``u1``): the expert of a residual that serves several frequencies at once
    (:meth:`ResidualPolicy.on_rows`). Row ``i`` gets exactly what its expert gives it alone."""

    def __init__(self, experts: Sequence[Policy], rows: Sequence[NDArray[np.int64]], n: int):
        self.experts, self.rows, self.n = list(experts), list(rows), n

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], FloatArray]:
        """SB3's ``predict`` on all ``n`` rows, each expert on its own."""
        obs = np.asarray(observation)
        u1 = np.zeros((self.n, 1)) if state is None else np.asarray(state, dtype=np.float64)
        action, u1_rows = predict_on_rows(
            self.experts,
            self.rows,
            self.n,
            obs,
            [u1[r] for r in self.rows],
            episode_start,
            deterministic,
            dtype=np.float32,
        )
        return action, scatter_rows(np.empty((self.n, 1)), self.rows, u1_rows, "expert state")

    def sigma(self, obs: NDArray[Any]) -> FloatArray:
        """Each row's sliding variable, by its expert (:func:`_sigma`)."""
        sigmas = [_sigma(e, obs[r]) for e, r in zip(self.experts, self.rows, strict=True)]
        return scatter_rows(np.empty(self.n), self.rows, sigmas, "sliding variable")


def augment_observation(
    obs: NDArray[Any], expert_action: NDArray[np.float32]
) -> NDArray[np.float32]:
    out = np.empty((obs.shape[0], obs.shape[1] + 1), dtype=np.float32)
    out[:, :-1] = obs
    out[:, -1] = expert_action
    return out


def combine_actions(
    expert_action: NDArray[Any], residual: Any, scale: float | FloatArray
) -> NDArray[np.float32]:
    """``clip(a_e + scale * clip(a, -1, 1), -1, 1)`` in float64, as float32 (N, 1)."""
    a = np.clip(np.asarray(residual, dtype=np.float64).reshape(-1), -1.0, 1.0)
    out = np.clip(np.asarray(expert_action, dtype=np.float64).reshape(-1) + scale * a, -1.0, 1.0)
    return out.astype(np.float32).reshape(-1, 1)


class ResidualPolicy:
    """Expert + bounded residual behind SB3's ``predict``, on the env's raw observations.

    Parameters
    ----------
    inner : policy
        SB3's ``predict`` on :func:`residual_observation_space` observations (an
        :class:`agents.policies.sb3_models.SB3Agent`, or a training model behind
        :class:`agents.rl.imitation.RawObsPolicy`), actions in [-1, 1].
    bound : float
        N m.
    expert : policy
        The expert (its ``predict`` threads ``u1`` through ``state``).
    tau_max : float
        The torque limit the actions are normalised by, N m.
    gate : float, optional
        The surface gate ``sigma_0`` (:func:`surface_gate`; the expert must have a
        ``surface``); None: the full bound everywhere.
    """

    def __init__(
        self,
        inner: Any,
        bound: float,
        expert: Policy,
        tau_max: float,
        gate: float | None = None,
    ) -> None:
        self.inner = inner
        self.tau_max = float(tau_max)
        self.bound = check_bound(bound, self.tau_max)
        self.scale = self.bound / self.tau_max
        self.expert = expert
        self.gate = check_gate(gate)

    def __repr__(self) -> str:
        return f"ResidualPolicy(bound={self.bound:g} N m, gate={self.gate}, inner={self.inner!r})"

    def __getattr__(self, name: str) -> Any:
        # the SB3 agent's metadata, algo, path, env_kwargs, check_compatible, ...
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def with_task(self, *, alpha: float, dt: float, tau_max: float) -> ResidualPolicy:
        """The same residual over the expert designed for ``alpha`` at ``dt``, ``tau_max``
        (:func:`agents.policies.registry.make_policy` calls it, as it tells every regulator)."""
        expert = _make_expert(alpha, dt, tau_max)
        return ResidualPolicy(self.inner, self.bound, expert, tau_max, self.gate)

    @staticmethod
    def on_rows(
        parts: Sequence[Any], rows: Sequence[NDArray[np.int64]], n: int
    ) -> ResidualPolicy | None:
        """The residuals ``parts`` acting on the disjoint ``rows`` of ``n`` rows as one
        policy, or None unless they are all residuals that differ only by their expert (one
        inner model, bound, gate and torque limit: what :meth:`with_task` makes for several
        frequencies).

        Each expert acts on its own rows (and the gate uses its sliding variable), and the
        inner model is asked once for all ``n`` rows instead of once per expert: the same
        actions, row for row, at one inner call per control period.
        """
        if not parts or not all(isinstance(p, ResidualPolicy) for p in parts):
            return None
        first = parts[0]
        same = (first.inner, first.bound, first.gate, first.tau_max)
        if any((p.inner, p.bound, p.gate, p.tau_max) != same for p in parts):
            return None
        experts = _ExpertsOnRows([p.expert for p in parts], rows, n)
        return ResidualPolicy(first.inner, first.bound, experts, first.tau_max, first.gate)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
        """SB3's ``PolicyPredictor.predict``.

        Parameters
        ----------
        observation : array_like, shape (6,) or (N, 6)
        state : ndarray, shape (N, 1), optional
            The expert's integral ``u1`` from the previous call (``None``: zeros).
        episode_start : array_like of bool, shape (N,), optional
            Rows whose expert restarts (``u1 = 0``) before acting.
        deterministic : bool
            The residual's mean (True) or a sample.

        Returns
        -------
        action : ndarray, float32, shape (N, 1) (or (1,)), in [-1, 1]
        state : ndarray, float64, shape (N, 1)
        """
        obs = np.asarray(observation)
        if obs.ndim not in (1, 2) or obs.shape[-1] != len(OBS_LOW):
            raise ValueError(f"observation must have shape (6,) or (N, 6), got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"observation must be finite (no NaN or inf), got {obs!r}")
        unbatched = obs.ndim == 1
        o = obs.reshape(-1, obs.shape[-1])
        a_e, new_state = self.expert.predict(o, state, episode_start)
        a_e = np.asarray(a_e, dtype=np.float32).reshape(-1)
        a_r, _ = self.inner.predict(augment_observation(o, a_e), deterministic=deterministic)
        scale: float | FloatArray = self.scale
        if self.gate is not None:
            scale = self.scale * surface_gate(_sigma(self.expert, o), self.gate)
        action = combine_actions(a_e, a_r, scale)
        return (action.reshape(1) if unbatched else action), np.asarray(new_state)
