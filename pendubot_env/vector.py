"""Natively batched ``PendubotTrack-v0/v1/v2``: a Gymnasium ``VectorEnv`` over one compiled kernel.

``gym.make_vec("PendubotTrack-v0", num_envs=N, vectorization_mode="vector_entry_point")``
returns :class:`PendubotTrackVectorEnv`. Every sub-environment is exactly the single env
:class:`~pendubot_env.env.PendubotTrackEnv`: the same constructor arguments (validated by
:func:`~pendubot_env.env.task_spec`), the same kernel (:class:`~pendubot_env.batch.PendubotBatch`,
on which the single env is a batch of one) and one ``numpy.random.Generator`` per sub-env, so
that sub-env ``i`` reset with ``seed = s + i`` follows a single env reset with that seed bit
for bit (Gymnasium's ``SyncVectorEnv`` convention).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from pendubot_env.batch import PendubotBatch
from pendubot_env.env import OBS_HIGH, OBS_LOW, task_spec
from pendubot_env.validation import check_reset_options

__all__ = ["PendubotTrackVectorEnv"]

_OPTION_KEYS = frozenset({"state", "exo_state", "reset_mask"})


class PendubotTrackVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], Any]):
    """``num_envs`` copies of ``PendubotTrack-v0`` in one compiled batch (next-step autoreset).

    Semantics are those of ``gymnasium.vector.SyncVectorEnv`` over the single env with the
    default ``AutoresetMode.NEXT_STEP``: after a sub-env terminates or truncates, the next
    :meth:`step` resets it (from its own generator), ignores its action and returns the reset
    observation with reward 0 and both flags False. ``info`` holds every key of the single
    env's info as an array of length ``num_envs``, with the ``_key`` boolean masks.

    Parameters
    ----------
    num_envs : int
        Number of sub-environments.
    render_mode : None or "rgb_array"
        ``render()`` returns one frame per sub-env.
    **env_kwargs
        The keyword arguments of :class:`~pendubot_env.env.PendubotTrackEnv`.

    Notes
    -----
    ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``; a list gives one seed each.
    ``reset(options=...)`` accepts ``"state"`` of shape (N, 4) or (4,), ``"exo_state"`` of
    shape (N, 2) or (2,) and ``"reset_mask"`` (bool, shape (N,)) to reset only some sub-envs.
    Actions must have shape (N, 1) and be finite; they are clipped to [-1, 1].
    """

    metadata = {  # noqa: RUF012
        "render_modes": ["rgb_array"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int, render_mode: str | None = None, **env_kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        config, self.params, self.exo = task_spec(**env_kwargs)
        self.batch = PendubotBatch(num_envs, config, self.params, self.exo)
        self.config = config
        self.num_envs = self.batch.num_envs
        self.dt = config.dt
        self.tau_max = self.params.tau_max
        self.max_episode_steps = config.max_episode_steps
        self.single_observation_space = spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._needs_reset = True
        self._renderer: Any = None

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:  # type: ignore[override]
        """The seed of each sub-env's generator (``None`` before the first reset)."""
        return tuple(self.batch.seeds)

    @property  # type: ignore[misc]
    def np_random(self) -> tuple[np.random.Generator | None, ...]:  # type: ignore[override]
        """Each sub-env's generator (as ``SyncVectorEnv.np_random``)."""
        return tuple(self.batch.generators)

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset all sub-envs (or those of ``options["reset_mask"]``); see the class notes."""
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)  # type: ignore[arg-type]
            if len(seeds) != n:
                raise ValueError(
                    f"If seeds are passed as a list the length must match num_envs={n} "
                    f"but got length={len(seeds)}."
                )
        opts = check_reset_options(options, _OPTION_KEYS)
        mask = opts.get("reset_mask")
        if mask is not None:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
                raise TypeError("options['reset_mask'] must be a numpy array of dtype bool")
            if mask.shape != (n,):
                raise ValueError(f"options['reset_mask'] must have shape ({n},), got {mask.shape}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must contain at least one True value")
        if mask is not None and self._needs_reset:
            raise ValueError("options['reset_mask'] needs a full reset() first")
        rows = np.arange(n) if mask is None else np.flatnonzero(mask)
        cfg = self.config
        state = exo = None
        if opts.get("state") is not None:
            value = np.asarray(opts["state"])
            value = np.broadcast_to(value, (n, 4)) if value.shape == (4,) else value
            state = cfg.check_start_state(value, (n,))[rows]
        if opts.get("exo_state") is not None:
            value = np.asarray(opts["exo_state"])
            value = np.broadcast_to(value, (n, 2)) if value.shape == (2,) else value
            exo = cfg.check_exo_state(value, (n,))[rows]
        self.batch.seed_rows(rows, [seeds[i] for i in rows.tolist()])
        self.batch.reset_rows(rows, state, exo)
        self._autoreset[rows] = False
        self._needs_reset = False
        return self.batch.obs.copy(), self.batch.info(mask)

    def step(
        self, actions: NDArray[np.float32]
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        """Step every sub-env (those done at the last step are reset instead)."""
        if self._needs_reset:
            raise RuntimeError("step() called before reset()")
        b = self.batch
        b.step(b.check_actions(actions), self._autoreset)
        terminated, truncated = b.terminated, b.truncated
        self._autoreset = terminated | truncated
        return b.obs, b.reward, terminated, truncated, b.info()

    def set_reward(self, **changes: Any) -> None:
        """Change every sub-env's reward settings from the next step on, as
        :meth:`pendubot_env.env.PendubotTrackEnv.set_reward` does for one env (its errors,
        before any change). The episodes go on."""
        config = self.config.with_reward(**changes)
        self.batch.set_config(config)
        self.config = config

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """One ``rgb_array`` frame per sub-env, or ``None`` without a render mode."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from pendubot_env.rendering import PendubotRenderer

            self._renderer = PendubotRenderer(
                self.params, human=False, fps=self.metadata["render_fps"]
            )
        b = self.batch
        return tuple(
            self._renderer.draw(
                tuple(b.s[:4, i].tolist()),
                float(b.exo_state[1, i]),
                float(b.k[i] * self.dt),
                float(b.tau[i]),
            )
            for i in range(self.num_envs)
        )

    def close_extras(self, **kwargs: Any) -> None:
        """Close the renderer, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
