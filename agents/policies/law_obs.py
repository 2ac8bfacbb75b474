"""The super-twisting law's two terms as policy inputs: what a clone needs to be as precise
as the expert.

The expert's torque is ``tau = -M1 |sigma|^(1/2) sign(sigma) + u1`` (eq. 20): a cusp on the
sliding variable ``sigma`` of eq. (36), a function of the observation, plus the integral
``u1``, whose rate is ``-M2 sign(sigma)``. An MLP of the observation cannot represent the
first term at the surface (its gain is unbounded there) and cannot know the second (it is
the law's memory, not in the observation). Given both, a clone tracks at the expert's level,
which a clone of the observation alone does not (``python -m benchmarks.bc_plateau``;
docs/rl.md, "Why the clone stops near 5e-3 rad"). The wrappers here append them:

``obs' = (q1, q2, dq1, dq2, w1, w2, s, u1 / tau_max)``, float32, with
``s = |sigma|^(1/2) sign(sigma)``,

both from the package's expert (``make_policy("expert")``: the nominal model, the computed
order-5 manifold, the paper's gains, the implicit discretisation) designed for the episode's
reference frequency ``alpha`` -- the training env's, and at evaluation each condition's, as
the regulators are told it. ``u1`` is the integral the expert holds at this step of the run:
0 at an episode's first observation, then the expert's own update from the previous
observation and integral (:meth:`controllers.policy.SuperTwistingExpert.predict`'s state).
It depends on the observations only, never on the executed action, so it is a deterministic
filter of the observations: a policy with it is a policy whose state is that integrator. It
runs the expert's law to compute it, as the residual agent's expert runs beside the agent:
this is an expert-guided input, not a pure-RL one.

``s`` is not bounded on the observation space (see :mod:`agents.policies.sliding_obs`): its
column's bounds are float32's largest finite values; ``u1`` is clamped by the law to
``[-tau_max, tau_max]``, so its column is in ``[-1, 1]``. A non-finite observation or feature
is a ``ValueError``.

* :class:`SuperTwistingTermsObservation` is a Gymnasium wrapper for one env (the state is
  ``u1``, reset with the env).
* :class:`VecSuperTwistingTerms` is an SB3 ``VecEnvWrapper`` for the batched VecEnvs (or any
  VecEnv of the task); a done row's ``infos[i]["terminal_observation"]`` gets the terms of the
  episode that ended, and the row's integral restarts at 0.

Both compute the terms by :func:`law_terms` on the float32 observations, so they agree bit
for bit. ``pendubot train`` trains with them through :mod:`agents.policies.obs_history` (the
Zoo key ``env_wrapper``), ``--bc`` and ``--dagger`` included; ``tests/test_law_obs.py`` checks
the terms against the expert's own law, the single wrapper, the vector one and the inputs that
``predict`` rebuilds against each other.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.policies.frequency_obs import check_frequencies, episode_frequency, venv_frequencies
from agents.policies.residual import ExpertBank
from agents.policies.sliding_obs import FEATURE_HIGH, episode_sliding, task_box

__all__ = [
    "SuperTwistingTermsObservation",
    "VecSuperTwistingTerms",
    "law_space",
    "law_terms",
]


def law_space(space: gym.spaces.Box) -> gym.spaces.Box:
    """The observation space with the two terms' columns appended: ``s`` in
    ``[-FEATURE_HIGH, FEATURE_HIGH]``, ``u1 / tau_max`` in ``[-1, 1]``."""
    low = np.append(space.low, [-FEATURE_HIGH, -1.0]).astype(np.float32)
    high = np.append(space.high, [FEATURE_HIGH, 1.0]).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def law_terms(
    obs: NDArray[Any], u1: NDArray[Any], alpha: Any, bank: ExpertBank
) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """The rows of observations with the terms appended, and the integrals of the next step.

    Parameters
    ----------
    obs : ndarray, shape (N, D)
        Observations whose first six columns are ``(q1, q2, dq1, dq2, w1, w2)``, as the env
        (or an inner wrapper) returns them.
    u1 : ndarray, shape (N,)
        The expert's integral at this step, N m (0 at an episode's first observation).
    alpha : float or array_like, shape (N,)
        The rows' reference frequencies, rad/s
        (:func:`agents.policies.frequency_obs.check_frequencies`).
    bank : ExpertBank
        The experts, one per frequency (its ``dt`` and ``tau_max`` are the env's).

    Returns
    -------
    frame : ndarray, float32, shape (N, D + 2)
        ``(obs, s, u1 / tau_max)``.
    u1_next : ndarray, float64, shape (N,)
        The integral the expert holds at the next step, from this observation and ``u1``.
    """
    o = np.asarray(obs, dtype=np.float32)
    o = o.reshape(-1, o.shape[-1])
    n = o.shape[0]
    if not np.isfinite(o).all():
        raise ValueError("the observation holds a non-finite value: no super-twisting terms")
    alphas = check_frequencies(alpha, n)
    u = np.asarray(u1, dtype=np.float64).reshape(n)
    s = episode_sliding(o, alphas, bank)
    u1_next = np.empty(n)
    for expert, sel in bank.by_frequency(alphas):
        _, state = expert.predict(o[sel], state=u[sel].reshape(-1, 1))
        u1_next[sel] = np.asarray(state, dtype=np.float64).reshape(-1)
    cols = np.stack([s, u / bank.tau_max], axis=1).astype(np.float32)
    return np.concatenate([o, cols], axis=1), u1_next


def _wrapped_space(space: gym.Space[Any], who: str) -> gym.spaces.Box:
    """:func:`law_space` of a wrapper's inner space (checked by ``task_box``)."""
    return law_space(task_box(space, who))


class SuperTwistingTermsObservation(gym.Wrapper[Any, Any, Any, Any]):
    """One env's observation with the law's terms ``s`` and ``u1 / tau_max`` appended (see
    module), by the expert designed for the episode's reference frequency.

    Parameters
    ----------
    env : gymnasium.Env
        A ``PendubotTrack`` env, possibly wrapped: a Box observation whose first six
        components are ``(q1, q2, dq1, dq2, w1, w2)``; ``env.unwrapped`` gives ``dt``,
        ``tau_max`` and the episode's ``episode_exo``.
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        who = type(self).__name__
        episode_frequency(env, who)  # a clear error now for an env without an exosystem
        self.observation_space = _wrapped_space(env.observation_space, who)
        base = env.unwrapped
        self.bank = ExpertBank(float(base.dt), float(base.tau_max))  # type: ignore[attr-defined]
        self._u1 = np.zeros(1)  # the integral of the next observation

    def _observe(self, obs: Any) -> NDArray[np.float32]:
        alpha = episode_frequency(self.env, type(self).__name__)
        frame, self._u1 = law_terms(np.asarray(obs)[None], self._u1, alpha, self.bank)
        return frame[0]

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._u1 = np.zeros(1)
        return self._observe(obs), info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._observe(obs), reward, terminated, truncated, info


class VecSuperTwistingTerms(VecEnvWrapper):
    """A VecEnv's observations with each row's terms ``s`` and ``u1 / tau_max`` appended.

    Parameters
    ----------
    venv : VecEnv
        A VecEnv of the task with SB3's same-step autoreset, with ``dt`` and ``tau_max``
        attributes; its rows' frequencies are read as
        :func:`agents.policies.frequency_obs.venv_frequencies` reads them.
    """

    def __init__(self, venv: VecEnv) -> None:
        space = _wrapped_space(venv.observation_space, type(self).__name__)
        super().__init__(venv, observation_space=space)
        dt, tau_max = float(venv.get_attr("dt")[0]), float(venv.get_attr("tau_max")[0])
        self.bank = ExpertBank(dt, tau_max)
        self._alpha = venv_frequencies(venv)
        self._u1 = np.zeros(self.num_envs)  # the integrals of the next observations

    def _observe(self, obs: NDArray[Any], u1: NDArray[np.float64]) -> NDArray[np.float32]:
        self.bank.retain(self._alpha)
        frame, self._u1 = law_terms(obs, u1, self._alpha, self.bank)
        return frame

    def reset(self) -> NDArray[np.float32]:
        obs = np.asarray(self.venv.reset())
        self._alpha = venv_frequencies(self.venv)
        return self._observe(obs, np.zeros(self.num_envs))

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        u1 = self._u1.copy()
        ended = np.flatnonzero(dones)
        for i in ended:  # the terms of the episode that ended, by its expert
            term = np.asarray(infos[i]["terminal_observation"])
            frame, _ = law_terms(term[None], u1[i : i + 1], self._alpha[i], self.bank)
            infos[i]["terminal_observation"] = frame[0]
        u1[ended] = 0.0
        self._alpha = venv_frequencies(self.venv)  # a done row's is its next episode's
        return self._observe(np.asarray(obs), u1), rewards, dones, infos
