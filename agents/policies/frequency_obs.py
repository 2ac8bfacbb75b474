"""A reference-frequency observation: the regulators are told the exosystem's frequency, an
MLP policy is not.

The task's observation ``(q1, q2, dq1, dq2, w1, w2)`` holds the exosystem's *state* ``w``,
from which a policy reads the reference ``r = w2`` and its amplitude ``|w|``, but not its
frequency ``alpha``: the reference's rate ``dr/dt = -alpha w1`` and acceleration
``-alpha^2 w2``, which a tracking controller needs, differ by a factor of 4 (16) between two
episodes with the same ``w`` at alpha 0.15 and 0.6 rad/s. The super-twisting expert and the
other regulators are built for the episode's ``alpha`` (it is part of the regulator problem);
a memoryless policy trained on several frequencies has to guess it. The wrappers here append
it, so that a policy trained with reference variation is told what the regulators are told:

``obs' = (q1, q2, dq1, dq2, w1, w2, alpha)``, ``alpha`` in rad/s, float32.

* :class:`ReferenceFrequencyObservation` is a Gymnasium ``ObservationWrapper`` for one env: it
  appends the episode's ``env.unwrapped.episode_exo.alpha`` (which a reset's ``options["exo"]``
  sets, as :class:`pendubot_env.wrappers.ReferenceVariation` does).
* :class:`VecReferenceFrequency` is an SB3 ``VecEnvWrapper`` for the batched VecEnvs
  (:class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv` gives each row's ``row_alpha``) or
  any VecEnv of the task (its sub-envs' ``episode_exo``): SB3's same-step autoreset returns the
  next episode's first observation, with the next episode's ``alpha``, and
  ``infos[i]["terminal_observation"]`` gets the finished episode's.

The frequency is bounded by :data:`FREQUENCY_HIGH` (the observation space is finite, as the
env's is); an episode above it is a ``ValueError``, never a clipped value. ``pendubot train``
trains with it through :mod:`agents.policies.obs_history` (the Zoo key ``env_wrapper``), and a
model trained with it is told each condition's ``alpha`` by
:func:`agents.policies.registry.make_policy`, as the regulators are. ``tests/test_frequency_obs.py``
checks the single and vector wrappers against each other and the inputs that ``predict``
rebuilds against the training pipeline's.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

__all__ = [
    "FREQUENCY_HIGH",
    "ReferenceFrequencyObservation",
    "VecReferenceFrequency",
    "append_frequency",
    "check_frequencies",
    "episode_frequency",
    "frequency_space",
    "venv_frequencies",
]

#: Upper bound of the appended frequency, rad/s: a reference period of 0.63 s, ten times the
#: fastest of suite v1 (0.6 rad/s) and beyond what the arm can follow with its 4 N m.
FREQUENCY_HIGH = 10.0


def check_frequencies(alpha: ArrayLike, n: int) -> NDArray[np.float64]:
    """``alpha`` broadcast to ``(n,)`` float64, each in ``(0, FREQUENCY_HIGH]`` rad/s, or a
    ``ValueError`` that names the value."""
    try:
        a = np.broadcast_to(np.asarray(alpha, dtype=np.float64), (n,))
    except (TypeError, ValueError):
        raise ValueError(f"alpha must be a number or one per row ({n}), got {alpha!r}") from None
    bad = ~(np.isfinite(a) & (a > 0.0) & (a <= FREQUENCY_HIGH))
    if bad.any():
        raise ValueError(
            f"alpha must be in (0, {FREQUENCY_HIGH}] rad/s to be observed, got {float(a[bad][0])}"
        )
    return a


def frequency_space(space: gym.spaces.Box) -> gym.spaces.Box:
    """The observation space with the frequency's bounds ``[0, FREQUENCY_HIGH]`` appended."""
    low = np.append(space.low, 0.0).astype(np.float32)
    high = np.append(space.high, FREQUENCY_HIGH).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def append_frequency(obs: NDArray[Any], alpha: NDArray[np.float64]) -> NDArray[np.float32]:
    """Rows of observations with their frequency appended, float32 ``(N, D + 1)``."""
    o = np.asarray(obs, dtype=np.float32).reshape(len(alpha), -1)
    return np.concatenate([o, alpha.astype(np.float32)[:, None]], axis=1)


def episode_frequency(env: gym.Env[Any, Any], who: str = "ReferenceFrequencyObservation") -> float:
    """The reference frequency of ``env``'s current episode, rad/s (its
    ``unwrapped.episode_exo.alpha``); a ``TypeError`` naming ``who`` for an env without one."""
    exo = getattr(env.unwrapped, "episode_exo", None)
    if exo is None:
        raise TypeError(
            f"{who} needs a PendubotTrack env (with episode_exo), got "
            f"{type(env.unwrapped).__name__}"
        )
    return float(exo.alpha)


def venv_frequencies(venv: VecEnv) -> NDArray[np.float64]:
    """The reference frequency of each row's current episode of a VecEnv of the task, rad/s
    ``(num_envs,)``: its ``row_alpha`` if it has one
    (:class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv`), else its sub-envs'
    ``episode_exo.alpha`` (``get_attr``), checked by :func:`check_frequencies`. After a step,
    a done row's is its next episode's."""
    rows = getattr(venv, "row_alpha", None)
    if rows is None:
        rows = [float(exo.alpha) for exo in venv.get_attr("episode_exo")]
    return check_frequencies(np.array(rows, dtype=np.float64), venv.num_envs).copy()


class ReferenceFrequencyObservation(gym.ObservationWrapper[Any, Any, Any]):
    """One env's observation with the episode's reference frequency appended (see module).

    Parameters
    ----------
    env : gymnasium.Env
        A ``PendubotTrack`` env, possibly wrapped (its ``unwrapped.episode_exo`` is read).
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        episode_frequency(env)  # a clear error now for an env without an exosystem
        assert isinstance(env.observation_space, gym.spaces.Box)
        self.observation_space = frequency_space(env.observation_space)

    def observation(self, observation: Any) -> Any:
        alpha = check_frequencies(episode_frequency(self.env), 1)
        return append_frequency(np.asarray(observation)[None], alpha)[0]


class VecReferenceFrequency(VecEnvWrapper):
    """A VecEnv's observations with each row's reference frequency appended.

    Parameters
    ----------
    venv : VecEnv
        A VecEnv of the task with SB3's same-step autoreset. Its rows' frequencies are its
        ``row_alpha`` if it has one (:class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv`,
        whose groups draw theirs at each block), else its sub-envs' ``episode_exo.alpha``
        (``get_attr``; the batched :class:`agents.rl.vec_env.PendubotSB3VecEnv` answers with
        its one task's).
    """

    def __init__(self, venv: VecEnv) -> None:
        assert isinstance(venv.observation_space, gym.spaces.Box)
        super().__init__(venv, observation_space=frequency_space(venv.observation_space))
        self.row_alpha_of_obs = self._alphas()  # the frequencies of the last observations

    def _alphas(self) -> NDArray[np.float64]:
        return venv_frequencies(self.venv)

    def reset(self) -> NDArray[np.float32]:
        obs = self.venv.reset()
        self.row_alpha_of_obs = self._alphas()
        return append_frequency(np.asarray(obs), self.row_alpha_of_obs)

    def step_wait(self) -> Any:
        before = self.row_alpha_of_obs  # the episodes that this step continues (or ends)
        obs, rewards, dones, infos = self.venv.step_wait()
        after = self._alphas()  # a done row's is its next episode's
        for i in np.flatnonzero(dones):
            term = np.asarray(infos[i]["terminal_observation"])
            infos[i]["terminal_observation"] = append_frequency(term[None], before[i : i + 1])[0]
        changed = ~np.asarray(dones, dtype=bool) & (after != before)
        if changed.any():  # a task changes only where an episode ends: a VecEnv bug otherwise
            row = int(np.flatnonzero(changed)[0])
            raise RuntimeError(
                f"row {row}: reference frequency changed from {before[row]} to {after[row]} "
                "within an episode"
            )
        self.row_alpha_of_obs = after
        return append_frequency(np.asarray(obs), after), rewards, dones, infos
