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
integral of :mod:`agents.policies.integral_obs`). ``sigma`` is not bounded on the
observation space (the regular form of eqs. (15)-(16) is singular where
``theta2 + theta3 cos q2 = 0``, ``|q2|`` near 2.59 rad, beyond the task's ``q2`` bound of pi/2
that ends an episode), so the appended column's bounds are float32's largest finite values
(:data:`FEATURE_HIGH`: a finite space, recorded in a model's file as the env's is); the feature
is never clipped, and a non-finite one is a ``ValueError``.

* :class:`SlidingVariableObservation` is a Gymnasium ``ObservationWrapper`` for one env.
* :class:`VecSlidingVariable` is an SB3 ``VecEnvWrapper`` for the batched VecEnvs (or any
  VecEnv of the task); ``infos[i]["terminal_observation"]`` gets the feature too.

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

from controllers.super_twisting import SlidingSurface

__all__ = [
    "FEATURE_HIGH",
    "SlidingVariableObservation",
    "VecSlidingVariable",
    "append_sliding",
    "design_surface",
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


def sliding_space(space: gym.spaces.Box) -> gym.spaces.Box:
    """The observation space with the feature's column appended (bounds
    ``-FEATURE_HIGH, FEATURE_HIGH``)."""
    low = np.append(space.low, -FEATURE_HIGH).astype(np.float32)
    high = np.append(space.high, FEATURE_HIGH).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def append_sliding(obs: NDArray[Any]) -> NDArray[np.float32]:
    """Rows of observations with the feature appended, float32 ``(N, D + 1)``."""
    o = np.asarray(obs, dtype=np.float32)
    o = o.reshape(-1, o.shape[-1])
    return np.concatenate([o, sliding_feature(o).astype(np.float32)[:, None]], axis=1)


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
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.observation_space = _wrapped_space(env.observation_space, type(self).__name__)

    def observation(self, observation: Any) -> Any:
        return append_sliding(np.asarray(observation)[None])[0]


class VecSlidingVariable(VecEnvWrapper):
    """A VecEnv's observations with each row's feature ``|sigma|^(1/2) sign(sigma)`` appended.

    Parameters
    ----------
    venv : VecEnv
        A VecEnv of the task (SB3's same-step autoreset: a done row's terminal observation,
        in ``infos[i]["terminal_observation"]``, gets its feature too).
    """

    def __init__(self, venv: VecEnv) -> None:
        space = _wrapped_space(venv.observation_space, type(self).__name__)
        super().__init__(venv, observation_space=space)

    def reset(self) -> NDArray[np.float32]:
        return append_sliding(np.asarray(self.venv.reset()))

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):
            term = np.asarray(infos[i]["terminal_observation"])
            infos[i]["terminal_observation"] = append_sliding(term[None])[0]
        return append_sliding(np.asarray(obs)), rewards, dones, infos
