"""Prescribed trajectories scored by the reward's specification (:mod:`pendubot_env.reference`).

The reward tests of every env version (``tests/test_reward_v1.py``, ``tests/test_reward_v2.py``,
through the fixtures of ``tests/conftest.py``) and the return tables of ``docs/rl.md``
(``benchmarks/regenerate_docs.py``, tables ``rl-returns-v1`` and ``rl-returns-v2``) use these
functions: trajectories built from the reference ``w2(t)``, not from a policy, so that the
returns measure the reward's definition alone.
"""

from __future__ import annotations

import numpy as np

from pendubot_env import reference as R  # noqa: N812 (the spec, read as R.step)
from pendubot_env.config import HALF_PI, TaskConfig
from pendubot_env.params import ExosystemParams

__all__ = ["prescribed_return", "reward_trajectories"]


def prescribed_return(
    states: np.ndarray,
    config: TaskConfig,
    exo: ExosystemParams,
    w0: np.ndarray,
    gamma: float = 1.0,
) -> tuple[float, int]:
    """The return and the length of a prescribed trajectory.

    Parameters
    ----------
    states : ndarray, shape (T, 4)
        The state after steps 1 ... T (zero torque).
    config, exo
        The task and its exosystem (:func:`pendubot_env.env.task_spec`).
    w0 : ndarray, shape (2,)
        The exosystem's initial state.
    gamma : float
        The discount: step ``k`` (from 1) counts with ``gamma ** (k - 1)``.

    Returns
    -------
    (float, int)
        The return and the number of steps counted: the episode ends at the first terminal
        state (:func:`reference.termination`), whose reward is the last one counted.
    """
    total, k = 0.0, 0
    for k, x in enumerate(states, start=1):
        s = R.TaskState(x, w0, np.asarray(k, dtype=np.int64))
        code = R.termination(x, True, config)
        terms = R.reward_terms(s, 0.0, code, config, exo)
        total += gamma ** (k - 1) * float(sum(terms.values()))
        if code:
            break
    return total, k


def reward_trajectories(
    config: TaskConfig, exo: ExosystemParams, w0: np.ndarray
) -> dict[str, np.ndarray]:
    """Three trajectories of ``config.max_episode_steps`` states from the reference ``w0``.

    Returns
    -------
    dict
        ``falling``: v0's cheat, ``q2 = w2`` exactly while ``q1`` falls from pi/2 to 0 in
        1.2 s (the slowest fall seen in the PPO runs on v0); ``balancing``: the arm up, link 2
        vertical, ``q2 = 0`` (no tracking: ``abs(e) = abs(w2)``); ``solved``: the task's
        solution, ``q2 = w2`` with link 2 vertical. Each of shape (T, 4).
    """
    T = config.max_episode_steps
    ks = np.arange(1, T + 1)
    w2 = R.exosystem(R.TaskState(np.zeros((T, 4)), np.tile(w0, (T, 1)), ks), config, exo)[:, 1]
    t = ks * config.dt
    zeros = np.zeros(T)
    return {
        "falling": np.column_stack(
            [HALF_PI * np.clip(1.0 - t / 1.2, -0.1, None), w2, zeros, zeros]
        ),
        "balancing": np.column_stack([np.full(T, HALF_PI), zeros, zeros, zeros]),
        "solved": np.column_stack([HALF_PI - w2, w2, zeros, zeros]),
    }
