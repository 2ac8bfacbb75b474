"""A sliding-variable observation: the shape of the super-twisting law as a policy input.

The super-twisting torque is ``tau = -M1 |sigma|^(1/2) sign(sigma) + u1`` (eq. 20) on the
sliding variable ``sigma`` of eq. (36), a smooth function of the state and the exosystem
state. Its first term is continuous but not Lipschitz at the surface ``sigma = 0``, where the
tracking happens: its gain ``M1 / (2 |sigma|^(1/2))`` grows without bound there, and a smooth
network (tanh MLP) can only approximate it with a finite one. Given
``s = |sigma|^(1/2) sign(sigma)`` as an input, a network can represent that term exactly, and
behaviour cloning tracks 5x more precisely (``python -m benchmarks.bc_plateau``; docs/rl.md,
"Why the clone stops near 5e-3 rad"). The wrappers here append ``s``:

``obs' = (q1, q2, dq1, dq2, w1, w2, s)``, float32,

with ``sigma`` from the expert's design surface: the package's expert (computed order-5
zero-output manifold, the paper's gains, eqs. (21)-(27) and (36)-(42)) for the nominal plant
and the design frequency ``alpha = 0.3`` rad/s. The feature is a function of the current
observation alone: it adds no information, only a shape, and no state (unlike the error
integral of :mod:`agents.policies.integral_obs`).

With ``episode_alpha=True`` the surface is instead that of the expert designed for the
episode's reference frequency (``make_policy("expert", alpha=...)``, as
:mod:`agents.policies.law_obs` designs its terms): the training env's ``alpha`` (each row's on
a randomised VecEnv), and at evaluation each condition's, as the regulators are told it. The
zero-output manifold, and with it ``sigma``, depends on ``alpha`` (eqs. (21)-(27)), so the
0.3 design's feature is not zero on the manifold of another reference; the episode's is. The
feature is then a function of the observation and ``alpha``, still without state.

``sigma`` is not bounded on the observation space (the regular form of eqs. (15)-(16) is
singular where ``theta2 + theta3 cos q2 = 0``, ``|q2|`` near 2.59 rad, beyond the task's ``q2``
bound of pi/2 that ends an episode), so the appended column's bounds are float32's largest
finite values (:data:`FEATURE_HIGH`: a finite space, recorded in a model's file as the env's
is); the feature is never clipped, and a non-finite one is a ``ValueError``.

* :class:`SlidingVariableObservation` is a Gymnasium ``ObservationWrapper`` for one env.
* :class:`VecSlidingVariable` is an SB3 ``VecEnvWrapper`` for the batched VecEnvs (or any
  VecEnv of the task); ``infos[i]["terminal_observation"]`` gets the feature too (with
  ``episode_alpha``, the feature of the episode that ended).

Both compute the feature by :func:`append_sliding` from float64 values of the float32
observation's first six columns, so they agree bit for bit. ``pendubot train`` trains with it
through :mod:`agents.policies.obs_history` (the Zoo key ``env_wrapper``);
``tests/test_sliding_obs.py`` checks the feature against the expert's own sliding variable and
the single wrapper, the vector one and the inputs that ``predict`` rebuilds against each other.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.policies.frequency_obs import check_frequencies, episode_frequency, venv_frequencies
from agents.policies.residual import ExpertBank
from controllers.super_twisting import SlidingSurface

__all__ = [
    "FEATURE_HIGH",
    "SlidingVariableObservation",
    "VecSlidingVariable",
    "append_sliding",
    "design_surface",
    "episode_sliding",
    "sliding_feature",
    "sliding_space",
    "task_box",
]


#: The bound of the appended column's space: float32's largest finite value (see module).
FEATURE_HIGH = float(np.finfo(np.float32).max)


@lru_cache(maxsize=1)
def design_surface() -> SlidingSurface:
    """The sliding surface of the package's expert (computed order-5 manifold, the paper's
    gains) for the nominal plant and ``alpha = 0.3`` rad/s, built once."""
    from controllers.policy import SuperTwistingExpert  # the compiled law: only when used

    return SuperTwistingExpert(manifold="computed", gains="paper").surface


def sliding_feature(
    obs: NDArray[Any], surface: SlidingSurface | None = None
) -> NDArray[np.float64]:
    """``|sigma|^(1/2) sign(sigma)`` of rows of observations ``(N, 6+)``, float64 ``(N,)``
    (columns beyond the sixth are ignored), on ``surface`` (default: :func:`design_surface`).
    A non-finite observation, or a state where the feature is not finite (or beyond
    float32), is a ``ValueError``."""
    o = np.asarray(obs, dtype=np.float64).reshape(-1, np.shape(obs)[-1])
    if not np.isfinite(o[:, :6]).all():
        raise ValueError("the observation holds a non-finite value: no sliding variable")
    surface = design_surface() if surface is None else surface
    sigma = np.asarray(surface.sigma(o[:, :4], o[:, 4:6]), dtype=np.float64)
    s = np.sqrt(np.abs(sigma)) * np.sign(sigma)
    bad = ~(np.abs(s) <= FEATURE_HIGH)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"the sliding variable is not finite at observation {o[row, :6].tolist()} (the "
            "regular form is singular there)"
        )
    return s


def episode_sliding(obs: NDArray[Any], alpha: Any, bank: ExpertBank) -> NDArray[np.float64]:
    """:func:`sliding_feature` of rows of observations ``(N, 6+)``, row ``i`` on the surface of
    ``bank``'s expert for ``alpha[i]`` (rad/s; a scalar for every row, checked by
    :func:`agents.policies.frequency_obs.check_frequencies`), float64 ``(N,)``."""
    o = np.asarray(obs)
    o = o.reshape(-1, o.shape[-1])
    alphas = check_frequencies(alpha, o.shape[0])
    s = np.empty(o.shape[0])
    for expert, rows in bank.by_frequency(alphas):
        s[rows] = sliding_feature(o[rows], expert.surface)  # type: ignore[attr-defined]
    return s


def sliding_space(space: gym.spaces.Box) -> gym.spaces.Box:
    """The observation space with the feature's column appended (bounds
    ``-FEATURE_HIGH, FEATURE_HIGH``)."""
    low = np.append(space.low, -FEATURE_HIGH).astype(np.float32)
    high = np.append(space.high, FEATURE_HIGH).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def append_sliding(
    obs: NDArray[Any], alpha: Any = None, bank: ExpertBank | None = None
) -> NDArray[np.float32]:
    """Rows of observations with the feature appended, float32 ``(N, D + 1)``: on the design
    surface, or with ``alpha`` and ``bank`` each row's on its frequency's
    (:func:`episode_sliding`)."""
    o = np.asarray(obs, dtype=np.float32)
    o = o.reshape(-1, o.shape[-1])
    if (alpha is None) != (bank is None):
        raise ValueError("append_sliding takes both alpha and bank, or neither")
    s = sliding_feature(o) if bank is None else episode_sliding(o, alpha, bank)
    return np.concatenate([o, s.astype(np.float32)[:, None]], axis=1)


def _episode_alpha(value: Any, who: str) -> bool:
    if not isinstance(value, bool):
        raise TypeError(f"{who}'s episode_alpha must be a bool, got {value!r}")
    return value


def task_box(space: gym.Space[Any], who: str) -> gym.spaces.Box:
    """``space`` if it is a Box of at least the task's 6 components (an observation wrapper's
    inner space), else a ``TypeError`` naming the wrapper ``who``."""
    if not isinstance(space, gym.spaces.Box) or space.shape is None or space.shape[-1] < 6:
        raise TypeError(
            f"{who} needs a Box observation of at least 6 components (q1, q2, dq1, dq2, w1, "
            f"w2), got {space}"
        )
    return space


def _wrapped_space(space: gym.Space[Any], who: str) -> gym.spaces.Box:
    """:func:`sliding_space` of a wrapper's inner space (:func:`task_box`)."""
    return sliding_space(task_box(space, who))


class SlidingVariableObservation(gym.ObservationWrapper[Any, Any, Any]):
    """One env's observation with the feature ``|sigma|^(1/2) sign(sigma)`` appended (see
    module).

    Parameters
    ----------
    env : gymnasium.Env
        A ``PendubotTrack`` env, possibly wrapped: a Box observation whose first six
        components are ``(q1, q2, dq1, dq2, w1, w2)``.
    episode_alpha : bool
        Whether the surface is the expert's for the episode's reference frequency (read from
        ``env.unwrapped.episode_exo``, with the env's ``dt`` and ``tau_max``) rather than the
        design frequency 0.3 rad/s (see module).
    """

    def __init__(self, env: gym.Env[Any, Any], episode_alpha: bool = False) -> None:
        super().__init__(env)
        who = type(self).__name__
        self.bank: ExpertBank | None = None
        if _episode_alpha(episode_alpha, who):
            episode_frequency(env, who)  # a clear error now for an env without an exosystem
            base = env.unwrapped
            self.bank = ExpertBank(float(base.dt), float(base.tau_max))  # type: ignore[attr-defined]
        self.observation_space = _wrapped_space(env.observation_space, who)

    def observation(self, observation: Any) -> Any:
        obs = np.asarray(observation)[None]
        if self.bank is None:
            return append_sliding(obs)[0]
        alpha = episode_frequency(self.env, type(self).__name__)
        return append_sliding(obs, alpha, self.bank)[0]


class VecSlidingVariable(VecEnvWrapper):
    """A VecEnv's observations with each row's feature ``|sigma|^(1/2) sign(sigma)`` appended.

    Parameters
    ----------
    venv : VecEnv
        A VecEnv of the task (SB3's same-step autoreset: a done row's terminal observation,
        in ``infos[i]["terminal_observation"]``, gets its feature too).
    episode_alpha : bool
        Whether each row's surface is the expert's for its episode's reference frequency
        (read as :func:`agents.policies.frequency_obs.venv_frequencies` reads them; the
        experts get the VecEnv's ``dt`` and ``tau_max`` attributes) rather than the design
        frequency's.
    """

    def __init__(self, venv: VecEnv, episode_alpha: bool = False) -> None:
        who = type(self).__name__
        space = _wrapped_space(venv.observation_space, who)
        super().__init__(venv, observation_space=space)
        self.bank: ExpertBank | None = None
        self._alpha: NDArray[np.float64] | None = None
        if _episode_alpha(episode_alpha, who):
            dt, tau_max = float(venv.get_attr("dt")[0]), float(venv.get_attr("tau_max")[0])
            self.bank = ExpertBank(dt, tau_max)
            self._alpha = venv_frequencies(venv)

    def _frequencies(self) -> NDArray[np.float64] | None:
        """The rows' current frequencies (None without ``episode_alpha``)."""
        if self.bank is None:
            return None
        alphas = venv_frequencies(self.venv)
        self.bank.retain(alphas)
        return alphas

    def reset(self) -> NDArray[np.float32]:
        obs = np.asarray(self.venv.reset())
        self._alpha = self._frequencies()
        return append_sliding(obs, self._alpha, self.bank)

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        ended = self._alpha  # a done row's terminal observation is its finished episode's
        for i in np.flatnonzero(dones):
            term = np.asarray(infos[i]["terminal_observation"])[None]
            alpha = None if ended is None else ended[i]
            infos[i]["terminal_observation"] = append_sliding(term, alpha, self.bank)[0]
        self._alpha = self._frequencies()
        return append_sliding(np.asarray(obs), self._alpha, self.bank), rewards, dones, infos
