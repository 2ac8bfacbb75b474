"""An error-integral observation: the expert has an integral state, an MLP
policy has none.

Both wrappers append one component to the observation ``(q1, q2, dq1, dq2, w1, w2)``: a leaky,
clipped integral of the tracking error ``e = q2 - w2`` over the episode,

``I_0 = 0`` at the reset observation, ``I_k = clip(lambda I_(k-1) + dt e_k, -c, c)``,
``lambda = exp(-dt / leak_time)``,

where ``e_k`` is read from the observation after step ``k``. The leak makes the integral
forget errors older than a few ``leak_time`` (default 5 s, 500 periods at dt = 0.01): a policy
input that stays stationary over a 30-s episode and bounded by ``|e| leak_time`` instead of
growing with the episode's length, while over the reference's period (about 6 s) it acts as an
integral. ``leak_time=None`` is the true integrator (``lambda = 1``): it keeps a constant
offset's whole history, which the leak forgets, at the price of an input that drifts with the
episode's length. The clip (default 1 rad s) bounds it where the arm falls (``|q2|`` up to pi).

* :class:`ErrorIntegralObservation` is a Gymnasium ``ObservationWrapper`` for one env.
* :class:`VecErrorIntegral` is an SB3 ``VecEnvWrapper`` for the batched
  :class:`agents.rl.vec_env.PendubotSB3VecEnv` (or any VecEnv of the task): SB3's same-step
  autoreset returns the reset observation of a finished row, whose integral restarts at 0,
  and ``infos[i]["terminal_observation"]`` gets the finished episode's last integral.

Both run :func:`integral_step` on float64 values of the float32 observation, so a
``DummyVecEnv`` of the single wrapper and the vector wrapper agree bit for bit
(``tests/test_integral_obs.py``). ``pendubot train`` trains with it through
:mod:`agents.policies.obs_history` (the Zoo key ``env_wrapper``).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from pendubot_env.validation import check_positive

__all__ = [
    "ErrorIntegralObservation",
    "VecErrorIntegral",
    "check_leak_time",
    "integral_parameters",
    "integral_space",
    "integral_step",
]

#: Index of ``q2`` and of ``w2`` in the task's observation.
Q2, W2 = 1, 5


def integral_step(
    integral: NDArray[np.float64], obs: NDArray[Any], *, decay: float, dt: float, clip: float
) -> NDArray[np.float64]:
    """``clip(decay * integral + dt * (q2 - w2), -clip, clip)`` for rows of observations."""
    o = np.asarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
    e = o[:, Q2] - o[:, W2]
    return np.clip(decay * integral + dt * e, -clip, clip)


def integral_space(space: gym.spaces.Box, clip: float) -> gym.spaces.Box:
    """The observation space with the integral's bounds ``[-clip, clip]`` appended."""
    low = np.append(space.low, -clip).astype(np.float32)
    high = np.append(space.high, clip).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def check_leak_time(leak_time: object) -> float | None:
    """A leak time constant: a finite real > 0 as a float, or None (no leak)."""
    if leak_time is None:
        return None
    if isinstance(leak_time, bool) or not isinstance(leak_time, numbers.Real):
        raise TypeError(f"leak_time must be a real number or None, got {type(leak_time).__name__}")
    leak = float(leak_time)
    if not (math.isfinite(leak) and leak > 0):
        raise ValueError(f"leak_time must be finite and > 0, or None for no leak, got {leak_time}")
    return leak


def integral_parameters(
    dt: float, leak_time: float | None, clip: float
) -> tuple[float, float, float]:
    """``(dt, decay, clip)`` checked: ``decay = exp(-dt / leak_time)``, 1 for ``leak_time``
    None (no leak); ``dt``, ``clip`` and a ``leak_time`` finite and > 0."""
    dt = check_positive(dt, "dt")
    leak = check_leak_time(leak_time)
    clip = check_positive(clip, "clip")
    return dt, 1.0 if leak is None else math.exp(-dt / leak), clip


def _append(obs: NDArray[Any], integral: NDArray[np.float64]) -> NDArray[np.float32]:
    o = np.asarray(obs, dtype=np.float32).reshape(len(integral), -1)
    return np.concatenate([o, integral.astype(np.float32)[:, None]], axis=1)


class ErrorIntegralObservation(gym.ObservationWrapper[Any, Any, Any]):
    """One env's observation with the leaky, clipped error integral appended (see module).

    Parameters
    ----------
    env : gymnasium.Env
        A ``PendubotTrack`` env (its observation's ``q2`` and ``w2`` are read).
    leak_time : float or None
        Time constant of the leak, s (default 5); None: no leak, the true integral.
    clip : float
        Bound of the integral, rad s (default 1).
    dt : float, optional
        Control period, s (default: the env's ``dt``).
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        leak_time: float | None = 5.0,
        clip: float = 1.0,
        dt: float | None = None,
    ) -> None:
        super().__init__(env)
        dt = float(env.unwrapped.dt) if dt is None else dt  # type: ignore[attr-defined]
        self.dt, self.decay, self.clip = integral_parameters(dt, leak_time, clip)
        self.leak_time = check_leak_time(leak_time)
        assert isinstance(env.observation_space, gym.spaces.Box)
        self.observation_space = integral_space(env.observation_space, self.clip)
        self.integral = np.zeros(1)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.integral = np.zeros(1)
        return _append(obs, self.integral)[0], info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.integral = integral_step(
            self.integral, obs, decay=self.decay, dt=self.dt, clip=self.clip
        )
        return _append(obs, self.integral)[0], reward, terminated, truncated, info

    def observation(self, observation: Any) -> Any:
        return _append(observation, self.integral)[0]


class VecErrorIntegral(VecEnvWrapper):
    """A VecEnv's observations with the leaky, clipped error integral appended, per row.

    Parameters
    ----------
    venv : VecEnv
        A VecEnv of the task with SB3's same-step autoreset (``PendubotSB3VecEnv``).
    leak_time : float or None
        As in :class:`ErrorIntegralObservation`.
    clip : float
        As in :class:`ErrorIntegralObservation`.
    dt : float, optional
        Control period, s (default: the first sub-env's ``dt``).
    """

    def __init__(
        self,
        venv: VecEnv,
        leak_time: float | None = 5.0,
        clip: float = 1.0,
        dt: float | None = None,
    ) -> None:
        dt = float(venv.get_attr("dt", [0])[0]) if dt is None else dt
        dt, decay, clip = integral_parameters(dt, leak_time, clip)
        assert isinstance(venv.observation_space, gym.spaces.Box)
        super().__init__(venv, observation_space=integral_space(venv.observation_space, clip))
        self.dt, self.decay, self.clip = dt, decay, clip
        self.leak_time = check_leak_time(leak_time)
        self.integral = np.zeros(self.num_envs)

    def reset(self) -> NDArray[np.float32]:
        obs = self.venv.reset()
        self.integral = np.zeros(self.num_envs)
        return _append(np.asarray(obs), self.integral)

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        obs = np.asarray(obs)
        kw = {"decay": self.decay, "dt": self.dt, "clip": self.clip}
        new = integral_step(self.integral, obs, **kw)
        for i in np.flatnonzero(dones):
            term = np.asarray(infos[i]["terminal_observation"])
            last = integral_step(self.integral[i : i + 1], term[None], **kw)
            infos[i]["terminal_observation"] = _append(term[None], last)[0]
            new[i] = 0.0  # the returned observation is the next episode's reset
        self.integral = new
        return _append(obs, self.integral), rewards, dones, infos
