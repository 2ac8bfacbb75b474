"""The training side of residual RL over the super-twisting expert.

:class:`ResidualVecEnv` is an SB3 ``VecEnvWrapper`` over the batched envs: the agent's action
is a bounded correction of the expert's torque, and its observation carries the expert's
action (:mod:`agents.policies.residual` defines both, and the predicting side,
:class:`agents.policies.residual.ResidualPolicy`). :func:`zero_init_residual`
zeroes the policy's last layer, so the untrained residual agent *is* the expert.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from numpy.typing import NDArray
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from agents.policies.residual import (
    ExpertBank,
    FloatArray,
    augment_observation,
    check_bound,
    check_gate,
    combine_actions,
    residual_observation_space,
)
from pendubot_env.env import OBS_LOW

__all__ = ["ResidualVecEnv", "zero_init_residual"]


class ResidualVecEnv(VecEnvWrapper):
    """The training env of a residual agent: ``venv``'s rows under expert + bounded residual.

    The wrapped ``venv`` (:class:`agents.rl.vec_env.PendubotSB3VecEnv` or
    :class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv`, whose ``row_alpha`` gives each
    row's exosystem frequency) receives ``clip(tau_e + bound a, +-tau_max) / tau_max``; the
    agent sees :func:`~agents.policies.residual.residual_observation_space` (also in
    ``terminal_observation``).

    Parameters
    ----------
    venv : VecEnv
        Over PendubotTrack rows (six observations, ``dt`` and ``tau_max`` attributes).
    bound : float
        N m (:func:`~agents.policies.residual.check_bound`).
    bank : ExpertBank, optional
        Default: the package's expert at ``venv``'s ``dt`` and ``tau_max``.
    gate : float, optional
        The surface gate ``sigma_0`` (:func:`~agents.policies.residual.surface_gate`); None:
        the full bound everywhere.
    """

    def __init__(
        self,
        venv: VecEnv,
        bound: float,
        bank: ExpertBank | None = None,
        gate: float | None = None,
    ) -> None:
        shape = getattr(venv.observation_space, "shape", None)
        if shape != (len(OBS_LOW),):
            raise ValueError(f"venv must have PendubotTrack's (6,) observations, got {shape}")
        dt, tau_max = float(venv.get_attr("dt")[0]), float(venv.get_attr("tau_max")[0])
        self.bound = check_bound(bound, tau_max)
        self.tau_max = tau_max
        self.scale = self.bound / tau_max
        self.bank = bank or ExpertBank(dt, tau_max)
        self.gate = check_gate(gate)
        super().__init__(venv, observation_space=residual_observation_space())
        n = self.num_envs
        self._gates = np.ones(n)
        self._u1 = np.zeros(n)
        self._u1_next = np.zeros(n)
        self._expert_action = np.zeros(n, dtype=np.float32)
        self._alpha = self._row_alpha()

    def _row_alpha(self) -> FloatArray:
        alpha = getattr(self.venv, "row_alpha", None)
        if alpha is None:
            exo = self.venv.get_attr("exo")[0]
            return np.full(self.num_envs, float(exo.alpha))
        return np.array(alpha, dtype=np.float64)

    def _observe(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        self._alpha = self._row_alpha()
        self.bank.retain(self._alpha)
        self._expert_action, self._u1_next, self._gates = self.bank.act(
            obs, self._u1, self._alpha, self.gate
        )
        return augment_observation(obs, self._expert_action)

    def reset(self) -> NDArray[np.float32]:
        """Reset ``venv`` and the experts' integrals."""
        obs = self.venv.reset()
        self._u1 = np.zeros(self.num_envs)
        return self._observe(np.asarray(obs))

    def step_async(self, actions: NDArray[Any]) -> None:
        """Apply ``expert + bound * actions`` (clipped); the experts' integrals advance."""
        a = np.asarray(actions, dtype=np.float64)
        if a.size != self.num_envs or not np.all(np.isfinite(a)):
            raise ValueError(f"actions must be {self.num_envs} finite numbers, got {a.shape}")
        self.venv.step_async(combine_actions(self._expert_action, a, self.scale * self._gates))
        self._u1 = self._u1_next

    def step_wait(self) -> VecEnvStepReturn:
        """Step ``venv``; a row whose episode ended restarts its expert (``u1 = 0``)."""
        obs, rewards, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones)
        if ended.size:
            term = [i for i in ended.tolist() if "terminal_observation" in infos[i]]
            if term:
                rows = np.array(term)
                final = np.stack([infos[i]["terminal_observation"] for i in term])
                # the expert's action at the final state, by the expert that was acting
                a_e, _, _ = self.bank.act(final, self._u1[rows], self._alpha[rows])
                aug = augment_observation(final, a_e)
                for j, i in enumerate(term):
                    infos[i]["terminal_observation"] = aug[j]
            self._u1 = self._u1.copy()
            self._u1[ended] = 0.0
        return self._observe(np.asarray(obs)), rewards, dones, infos


def zero_init_residual(model: BaseAlgorithm) -> None:
    """Zero the last layer of ``model``'s actor, so its deterministic action is exactly 0.

    PPO (a Gaussian actor): ``action_net``; SAC, TQC, CrossQ (squashed): the actor's ``mu``
    (``tanh(0) = 0``). Other actor kinds are a ``ValueError``.
    """
    from agents.policies.sb3_models import spec_of

    kind = spec_of(model).actor
    if kind == "gaussian":
        layer: Any = model.policy.action_net
    elif kind == "squashed":
        layer = model.actor.mu  # type: ignore[attr-defined]
    else:
        raise ValueError(f"a residual agent needs a gaussian or squashed actor, not {kind}")
    with th.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
