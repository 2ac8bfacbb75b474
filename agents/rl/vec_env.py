"""Stable-Baselines3 ``VecEnv`` over the batched PendubotTrack-v0/v1/v2 core.

SB3 does not accept a Gymnasium ``VectorEnv``; :class:`PendubotSB3VecEnv` exposes the same
compiled batch (:class:`pendubot_env.batch.PendubotBatch`) with SB3's semantics: a sub-env
that terminates or truncates is reset within the same ``step_wait``, its last observation is
in ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` is
``truncated and not terminated``, exactly as ``DummyVecEnv`` over the single env does.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from pendubot_env.batch import PendubotBatch
from pendubot_env.env import PendubotTrackEnv

__all__ = ["PendubotSB3VecEnv"]


class PendubotSB3VecEnv(VecEnv):
    """``num_envs`` PendubotTrack-v0 tasks as one SB3 ``VecEnv``.

    Parameters
    ----------
    num_envs : int
        Number of sub-environments.
    full_info : bool
        If True, every ``infos[i]`` also holds the single env's info keys (state,
        exo_state, reference, tracking_error, torque, time, reward terms,
        termination_reason), as ``DummyVecEnv`` gives them; False (the default) keeps
        only SB3's keys, which is much cheaper for thousands of envs.
    episode_info : bool
        With ``full_info`` False: if True, the ``infos[i]`` of a sub-env whose episode ended
        in this step (and only those) also hold the single env's info keys, which is what
        ``VecMonitor(info_keywords=...)`` reads, at the cost of the few rows that end.
    **env_kwargs
        The keyword arguments of :class:`pendubot_env.env.PendubotTrackEnv`.

    Notes
    -----
    Seeding follows SB3: :meth:`seed` (or ``reset`` after it) seeds sub-env ``i`` with
    ``seed + i``; autoreset draws continue each sub-env's own generator.
    """

    def __init__(
        self,
        num_envs: int,
        *,
        full_info: bool = False,
        episode_info: bool = False,
        **env_kwargs: Any,
    ) -> None:
        #: A single env of the same task: what ``get_attr`` and ``env_method`` address.
        self.template = PendubotTrackEnv(**env_kwargs)
        t = self.template
        self.batch = PendubotBatch(num_envs, t.config, t.params, t.exo)
        t = self.template
        super().__init__(self.batch.num_envs, t.observation_space, t.action_space)
        self.full_info = bool(full_info)
        self.episode_info = bool(episode_info)
        self._needs_reset = True
        self._actions: NDArray[np.float64] | None = None
        self._rows = np.arange(self.num_envs)

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> NDArray[np.float32]:
        """Reset every sub-env (with the seeds of :meth:`seed`, if any, then clear them)."""
        b = self.batch
        b.seed_rows(self._rows, [s if s is None else int(s) for s in self._seeds])
        state = exo = None
        opts = self._options[0] if self._options else {}
        if opts:
            unknown = set(opts) - {"state", "exo_state"}
            if unknown:
                raise ValueError(f"unknown reset option(s) {sorted(unknown)}")
            n = (self.num_envs,)
            if opts.get("state") is not None:
                state = b.config.check_start_state(np.broadcast_to(opts["state"], (*n, 4)), n)
            if opts.get("exo_state") is not None:
                exo = b.config.check_exo_state(np.broadcast_to(opts["exo_state"], (*n, 2)), n)
        b.reset_rows(self._rows, state, exo)
        self._needs_reset = False
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return b.obs.copy()

    def step_async(self, actions: NDArray[Any]) -> None:
        """Store the actions, shape (N, 1) (or (N,)), validated like the single env's."""
        a = np.asarray(actions)
        self._actions = self.batch.check_actions(a.reshape(-1, 1) if a.ndim == 1 else a)

    def step_wait(self) -> VecEnvStepReturn:
        """Step all sub-envs and reset the finished ones at once (SB3 semantics)."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        if self._needs_reset:
            raise RuntimeError("step() called before reset()")
        b = self.batch
        b.step(self._actions)
        self._actions = None
        terminated, truncated = b.terminated, b.truncated
        dones = terminated | truncated
        rewards = b.reward.astype(np.float32)
        time_limit = (truncated & ~terminated).tolist()
        if self.full_info:
            infos: list[dict[str, Any]] = [b.info_row(i) for i in range(self.num_envs)]
            for i in range(self.num_envs):
                infos[i]["TimeLimit.truncated"] = time_limit[i]
        else:
            infos = [{"TimeLimit.truncated": t} for t in time_limit]
        if dones.any():
            rows = np.flatnonzero(dones)
            final = b.obs[rows].copy()
            for j, i in enumerate(rows.tolist()):
                if self.episode_info and not self.full_info:
                    infos[i] = {**b.info_row(i), **infos[i]}
                infos[i]["terminal_observation"] = final[j]
            b.reset_rows(rows)
        return b.obs, rewards, dones, infos  # a fresh array at every step

    def set_reward(self, **changes: Any) -> None:
        """Change every sub-env's reward settings from the next step on (the template's
        :meth:`~pendubot_env.env.PendubotTrackEnv.set_reward`; its errors, before any
        change). The episodes go on."""
        self.template.set_reward(**changes)
        self.batch.set_config(self.template.config)

    def close(self) -> None:
        """Nothing to release."""

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds ``seed + i`` for the next :meth:`reset` (SB3's convention)."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**32 - 1))
        self._seeds = [seed + i for i in range(self.num_envs)]
        return list(self._seeds)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the (shared) template env, once per selected sub-env."""
        value = getattr(self.template, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Not supported: the sub-envs share one validated configuration."""
        raise AttributeError(
            f"cannot set {attr_name!r}: PendubotSB3VecEnv sub-envs share one configuration; "
            "build a new PendubotSB3VecEnv instead"
        )

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the template env (e.g. ``"get_wrapper_attr"``) per sub-env."""
        fn = getattr(self.template, method_name)
        return [fn(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """The sub-envs are never wrapped."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[NDArray[Any] | None]:
        """No rendering."""
        return [None for _ in range(self.num_envs)]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
