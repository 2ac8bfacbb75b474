"""Natively batched ``PendubotTrack-v0``: a Gymnasium ``VectorEnv`` over one compiled kernel.

``gym.make_vec("PendubotTrack-v0", num_envs=N, vectorization_mode="vector_entry_point")``
returns :class:`PendubotTrackVectorEnv`. Every sub-environment is exactly the single env
:class:`~pendubot_env.env.PendubotTrackEnv`: the same constructor arguments (validated by
the single env's own constructor), the same kernels (:mod:`pendubot_env.task`, which runs
:func:`~pendubot_env.integrators.rk4_kernel`'s arithmetic row by row), and one
``numpy.random.Generator`` per sub-env, so that sub-env ``i`` reset with ``seed = s + i``
follows a single env reset with that seed bit for bit (Gymnasium's ``SyncVectorEnv``
convention). The state is kept as a structure of arrays so that the kernel vectorises.

:class:`PendubotBatch` is the batched core without any autoreset policy; the Gymnasium
vector env (next-step autoreset) and the SB3 ``VecEnv`` of :mod:`agents.vec_env`
(same-step autoreset) are thin layers over it.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from pendubot_env._pcg64 import load_states, store_states
from pendubot_env._validation import check_int, check_reset_options
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.task import (
    EXO_TABLE_MAX,
    OUT_ERROR,
    OUT_R_TORQUE,
    OUT_R_TRACK,
    OUT_REFERENCE,
    OUT_REWARD,
    OUT_TIME,
    OUT_TORQUE,
    TERMINATION_REASONS,
    clip_observation,
    exo_table,
    task_batch_reset,
    task_batch_step,
)

__all__ = ["PendubotBatch", "PendubotTrackVectorEnv"]

_REASONS = np.array(TERMINATION_REASONS, dtype=object)
_EMPTY_REASONS = np.full(65536, "", dtype=object)
_OPTION_KEYS = frozenset({"state", "exo_state", "reset_mask"})
_INFO_KEYS = (
    "state",
    "exo_state",
    "reference",
    "tracking_error",
    "torque",
    "time",
    "reward_tracking",
    "reward_torque",
    "termination_reason",
)
_MASK_KEYS = tuple(f"_{key}" for key in _INFO_KEYS)


@numba.njit(cache=True)
def _observe_rows(
    rows: NDArray[np.int64], x: NDArray[np.float64], w: NDArray[np.float64], obs: Any
) -> None:
    for j in range(rows.shape[0]):
        i = rows[j]
        o = clip_observation(x[0, i], x[1, i], x[2, i], x[3, i])
        obs[i, 0], obs[i, 1], obs[i, 2], obs[i, 3] = o[0], o[1], o[2], o[3]
        obs[i, 4], obs[i, 5] = w[0, i], w[1, i]


@numba.njit(cache=True, error_model="numpy")
def _nonzero_rows(code: Any) -> NDArray[np.int64]:
    """``np.flatnonzero(code)`` for int8 codes, mostly zero: eight codes at a time."""
    n = code.shape[0]
    out = np.empty(n, np.int64)
    c = 0
    nw = n // 8
    words = code[: 8 * nw].view(np.uint64)  # all-zero groups of eight are skipped
    for w in range(nw):
        if words[w] != 0:
            for i in range(8 * w, 8 * w + 8):
                if code[i] != 0:
                    out[c] = i
                    c += 1
    for i in range(8 * nw, n):
        if code[i] != 0:
            out[c] = i
            c += 1
    return out[:c]


_FAST_ACTION_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


@numba.njit(cache=True, error_model="numpy")
def _actions_f64(actions: Any) -> tuple[NDArray[np.float64], bool]:
    """Column ``actions[:, 0]`` as a new float64 array, and whether all are finite."""
    n = actions.shape[0]
    out = np.empty(n)
    bad = 0  # an integer sum, which vectorises (a float or bool reduction does not)
    for i in range(n):
        v = np.float64(actions[i, 0])
        out[i] = v
        bad += 0 if math.isfinite(v) else 1
    return out, bad == 0


class PendubotBatch:
    """``num_envs`` independent PendubotTrack-v0 tasks advanced together.

    Parameters
    ----------
    num_envs : int
        Number of sub-environments (>= 1).
    **env_kwargs
        The keyword arguments of :class:`~pendubot_env.env.PendubotTrackEnv` (an unknown
        one is a ``TypeError`` from that constructor); ``render_mode`` is not accepted.

    Attributes
    ----------
    config : PendubotTrackEnv
        A single env built from ``env_kwargs``: its validated settings are the batch's.
    x : ndarray, shape (4, N)
        Plant states ``(q1, q2, dq1, dq2)`` as rows (structure of arrays).
    w0, w : ndarray, shape (2, N)
        Exosystem state at the start of each episode, and now.
    k : ndarray of int64, shape (N,)
        Steps since each sub-env's reset.
    code : ndarray of int8, shape (N,)
        Termination code of the last step (index into ``TERMINATION_REASONS``).
    obs : ndarray of float32, shape (N, 6)
        The current observations.
    reward, tau : ndarray, shape (N,)
        Reward and torque (N m) of the last step.
    terms : ndarray, shape (3, N)
        Tracking error, tracking reward, torque reward of the last step.
    truncated : ndarray of bool, shape (N,)

    Notes
    -----
    Every :meth:`step` writes its outputs into newly allocated arrays (``obs``, ``reward``,
    ...), so the arrays of an earlier step that a caller kept are never overwritten; the
    step's ``info`` arrays are those very arrays (no copies on the hot path).

    The sub-envs' generators are ``numpy.random.Generator`` objects, as for the single env;
    their ``PCG64`` states are mirrored in a ``uint64`` array that the compiled kernels
    advance (:mod:`pendubot_env._pcg64`), and :attr:`generators` writes them back first.
    """

    def __init__(self, num_envs: int, **env_kwargs: Any) -> None:
        num_envs = check_int(num_envs, "num_envs")
        if "render_mode" in env_kwargs:
            raise TypeError("PendubotBatch does not render; render_mode is not accepted")
        self.config = PendubotTrackEnv(**env_kwargs)
        c = self.config
        n = self.num_envs = num_envs
        self._step_args = (
            c.tau_max, c._h, c.substeps, c._coeffs, c._alpha, c.dt, c.tracking_scale,
            c.torque_weight, c.q1_bound, c.q2_bound, c.max_episode_steps,
        )  # fmt: skip
        self._reset_args = (
            c.init_angle_range, c.init_velocity_range, *c.phase_range, c.exo.amplitude,
        )  # fmt: skip
        # (sin, cos)(alpha k dt) for every step count of an episode (at most 1 MiB)
        self._exo_table = exo_table(c._alpha, c.dt, min(c.max_episode_steps, EXO_TABLE_MAX) + 1)
        self.x = np.zeros((4, n))
        self.x[0] = 0.5 * np.pi
        self.w0 = np.zeros((2, n))
        self.w0[1] = c.exo.amplitude
        self.w = self.w0.copy()
        self.k = np.zeros(n, dtype=np.int64)
        self.code = np.zeros(n, dtype=np.int8)
        self._work = np.zeros((5, n))
        self._no_reset = np.zeros(n, dtype=np.bool_)
        self._rng = np.zeros((n, 4), dtype=np.uint64)
        self._reason_arrays = _ReasonArrays()
        self._all_rows = np.ones(n, dtype=np.bool_)
        self._all_rows.flags.writeable = False
        self._generators: list[np.random.Generator | None] = [None] * n
        self._unseeded = n  # number of sub-envs without a generator yet
        self._rng_dirty = False
        self.seeds: list[int | None] = [None] * n
        self._new_outputs()

    def _new_outputs(self, alloc: Any = np.zeros) -> None:
        # the arrays a step (or a reset) writes and hands out; ``alloc`` is np.zeros or,
        # for a step that writes every element, np.empty
        n = self.num_envs
        self.obs = alloc((n, 6), dtype=np.float32)
        self._out = out = alloc((7, n))
        self.reward, self.tau, self.terms = out[OUT_REWARD], out[OUT_TORQUE], out[OUT_ERROR:5]
        self._state_out = alloc((n, 4))
        self._exo_out = alloc((n, 2))
        self._flags = alloc((2, n), dtype=np.bool_)
        self.truncated = self._flags[1]

    def _copy_outputs(self) -> None:
        # before an in-place update of some rows: the arrays handed out stay untouched
        self.obs = self.obs.copy()
        self._out = out = self._out.copy()
        self.reward, self.tau, self.terms = out[OUT_REWARD], out[OUT_TORQUE], out[OUT_ERROR:5]
        self._state_out = self._state_out.copy()
        self._exo_out = self._exo_out.copy()
        self._flags = self._flags.copy()
        self.truncated = self._flags[1]

    # ------------------------------------------------------------------ seeding
    @property
    def generators(self) -> list[np.random.Generator | None]:
        """Each sub-env's generator (``None`` before its first reset), brought up to date."""
        if self._rng_dirty:
            rows = [i for i, g in enumerate(self._generators) if g is not None]
            store_states(self._generators, rows, self._rng)  # type: ignore[arg-type]
            self._rng_dirty = False
        return self._generators

    def seed_rows(self, rows: NDArray[np.int64], seeds: Sequence[int | None]) -> None:
        """Give each sub-env in ``rows`` a generator as ``Env.reset(seed=...)`` does."""
        gens = self.generators
        new = []
        for i, s in zip(rows.tolist(), seeds, strict=True):
            if s is not None or gens[i] is None:
                self._unseeded -= gens[i] is None
                gens[i], self.seeds[i] = seeding.np_random(s)
                new.append(i)
        load_states(gens, new, self._rng)  # type: ignore[arg-type]

    # ------------------------------------------------------------------ reset / step
    def reset_rows(
        self,
        rows: NDArray[np.int64],
        state: NDArray[np.float64] | None = None,
        exo_state: NDArray[np.float64] | None = None,
    ) -> None:
        """Start new episodes in ``rows``: five uniforms from each sub-env's generator.

        ``state`` (len(rows), 4) and ``exo_state`` (len(rows), 2), already validated,
        override the random start, as the single env's reset options do (the uniforms are
        drawn all the same, as there).
        """
        rows = np.asarray(rows, dtype=np.int64)
        if self._unseeded:
            self.seed_rows(rows, [None] * len(rows))
        task_batch_reset(rows, self._rng, self.x, self.w0, *self._reset_args)
        self._rng_dirty = True
        if state is not None:
            self.x[:, rows] = state.T
        if exo_state is not None:
            self.w0[:, rows] = exo_state.T
        self.w[:, rows] = self.w0[:, rows]
        self.k[rows] = 0
        self.code[rows] = 0
        self._copy_outputs()
        out = self._out
        out[:, rows] = 0.0
        out[OUT_ERROR, rows] = self.x[1, rows] - self.w[1, rows]
        out[OUT_REFERENCE, rows] = self.w[1, rows]
        self._state_out[rows] = self.x[:, rows].T
        self._exo_out[rows] = self.w[:, rows].T
        self._flags[:, rows] = False
        _observe_rows(rows, self.x, self.w, self.obs)

    def check_actions(self, actions: Any) -> NDArray[np.float64]:
        """The actions as a fresh float64 array of shape (N,); ``ValueError`` if invalid."""
        if (
            isinstance(actions, np.ndarray)
            and actions.dtype in _FAST_ACTION_DTYPES
            and actions.shape == (self.num_envs, 1)
        ):
            a, finite = _actions_f64(actions)  # one compiled pass instead of three
        else:
            try:
                a = np.array(actions, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(
                    f"actions must be a float array of shape ({self.num_envs}, 1)"
                ) from None
            if a.shape != (self.num_envs, 1):
                raise ValueError(
                    f"actions must have shape ({self.num_envs}, 1), got shape {a.shape}"
                )
            a = a.reshape(self.num_envs)
            finite = bool(np.all(np.isfinite(a)))
        if not finite:
            raise ValueError("actions must be finite (no NaN or inf)")
        return a

    def step(
        self, actions: NDArray[np.float64], resetting: NDArray[np.bool_] | None = None
    ) -> None:
        """One step of every sub-env; rows in ``resetting`` start a new episode instead.

        ``actions`` is the output of :meth:`check_actions` (clipped in place). A resetting
        row draws its start from its generator (no reset options) and ignores its action.
        """
        if resetting is None:
            resetting = self._no_reset
        elif self._unseeded and resetting.any():
            rows = np.flatnonzero(resetting)
            self.seed_rows(rows, [None] * len(rows))
        self._new_outputs(np.empty)
        task_batch_step(
            self.x, self.w0, self.w, self.k, self.code, actions, resetting, self._rng,
            self._work, self.obs, self._out, self._state_out, self._exo_out,
            self._flags, self._exo_table, *self._step_args, *self._reset_args,
        )  # fmt: skip
        self._rng_dirty = True

    def info(self, mask: NDArray[np.bool_] | None = None, copy: bool = True) -> dict[str, Any]:
        """The single env's info keys as arrays, with ``_key`` masks (``SyncVectorEnv``).

        Rows outside ``mask`` hold zeros (``None`` for ``termination_reason``). With
        ``copy=False`` the arrays are the batch's output arrays themselves (fresh at every
        :meth:`step`), and ``termination_reason`` is a read-only array that is refilled
        once nobody holds it any more (:class:`_ReasonArrays`); call it at most once per
        step. Without a ``mask`` (or an all-True one) the ``_key`` masks are one read-only
        all-True array.
        """
        out = self._out
        if copy:
            out = out.copy()
        info: dict[str, Any] = {
            "state": self._state_out.copy() if copy else self._state_out,
            "exo_state": self._exo_out.copy() if copy else self._exo_out,
            "reference": out[OUT_REFERENCE],
            "tracking_error": out[OUT_ERROR],
            "torque": out[OUT_TORQUE],
            "time": out[OUT_TIME],
            "reward_tracking": out[OUT_R_TRACK],
            "reward_torque": out[OUT_R_TORQUE],
            "termination_reason": (
                self._reason_arrays.get(self.code)
                if not copy and (mask is None or mask.all())
                else _reasons(self.code)
            ),
        }
        if mask is not None and not mask.all():
            off = ~mask
            for key in _INFO_KEYS:
                info[key][off] = None if key == "termination_reason" else 0
        if mask is None or mask.all():
            # every row has every key: one read-only all-True array, shared by the keys and
            # the steps (nobody can change it)
            info.update(dict.fromkeys(_MASK_KEYS, self._all_rows))
        else:
            masks = np.empty((len(_INFO_KEYS), self.num_envs), dtype=np.bool_)
            masks[:] = mask
            info.update(zip(_MASK_KEYS, masks, strict=True))
        return info

    @property
    def terminated(self) -> NDArray[np.bool_]:
        """Termination flags of the last step (a new array)."""
        return self.code != 0


def _reasons(code: NDArray[np.int8], nz: NDArray[np.int64] | None = None) -> NDArray[Any]:
    """``info["termination_reason"]``: a new (writable) object array of str.

    ``nz``: ``_nonzero_rows(code)`` if the caller has it already.
    """
    n = code.shape[0]
    out = _EMPTY_REASONS[:n].copy() if n <= _EMPTY_REASONS.shape[0] else np.full(n, "", object)
    if nz is None:
        nz = _nonzero_rows(code)
    if nz.size:
        out[nz] = _REASONS[code[nz]]
    return out


class _ReasonArrays:
    """Read-only ``termination_reason`` arrays, refilled once nobody holds them any more.

    Making and freeing an object array of ``N`` str costs about 8 ns per element (every
    element is reference-counted), most of the info dict of a step. This keeps a few
    arrays and hands out a read-only view of one: an array whose view and base are
    referenced by nothing but this pool (so no caller kept it, the info dict it was in, or
    a view of it) gets the new reasons written into the rows that change; otherwise a new
    array is made. A caller cannot change one in place (``ValueError``, its base is
    read-only too), so what a later step hands out never shows a caller's edit. The
    reference counts to compare with are measured when an array is made, in the same way.
    """

    _SIZE = 3  # a loop that keeps the last step's info needs two

    def __init__(self) -> None:
        # [base, view, rows that hold a reason, refcount of base, refcount of view]
        self._pool: list[list[Any]] = []
        self.made = 0  # arrays made so far (the others were refilled)

    def get(self, code: NDArray[np.int8]) -> NDArray[Any]:
        nz = _nonzero_rows(code)
        for entry in self._pool:
            base, view = entry[0], entry[1]
            if (
                sys.getrefcount(view) == entry[4]
                and sys.getrefcount(base) == entry[3]
                and not base.flags.writeable
            ):
                if entry[2].size or nz.size:
                    base.flags.writeable = True
                    # put, with object-array values: a third of the time of base[rows] = ...
                    base.put(entry[2], _REASONS[:1])
                    base.put(nz, _REASONS.take(code[nz]))
                    base.flags.writeable = False
                entry[2] = nz
                return view
        base = _reasons(code, nz)
        self.made += 1
        base.flags.writeable = False
        view = base.view()
        entry = [base, view, nz, 0, 0]
        if len(self._pool) >= self._SIZE:
            self._pool.pop(0)  # the oldest stays with whoever holds it
        self._pool.append(entry)
        entry[3], entry[4] = sys.getrefcount(base), sys.getrefcount(view)
        return view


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
        self.batch = PendubotBatch(num_envs, **env_kwargs)
        cfg = self.batch.config
        self.num_envs = self.batch.num_envs
        self.params, self.exo, self.dt = cfg.params, cfg.exo, cfg.dt
        self.max_episode_steps = cfg.max_episode_steps
        self.single_observation_space = cfg.observation_space
        self.single_action_space = cfg.action_space
        self.observation_space = batch_space(cfg.observation_space, self.num_envs)
        self.action_space = batch_space(cfg.action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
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
        rows = np.arange(n) if mask is None else np.flatnonzero(mask)
        cfg = self.batch.config
        state = exo = None
        if opts.get("state") is not None:
            value = np.asarray(opts["state"])
            value = np.broadcast_to(value, (n, 4)) if value.shape == (4,) else value
            state = cfg._check_state_option(value, (n,))[rows]
        if opts.get("exo_state") is not None:
            value = np.asarray(opts["exo_state"])
            value = np.broadcast_to(value, (n, 2)) if value.shape == (2,) else value
            exo = cfg._check_exo_option(value, (n,))[rows]
        self.batch.seed_rows(rows, [seeds[i] for i in rows.tolist()])
        self.batch.reset_rows(rows, state, exo)
        self._autoreset[rows] = False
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
        b = self.batch
        a = b.check_actions(actions)
        b.step(a, self._autoreset)
        terminated, truncated = b._flags
        self._autoreset = terminated | truncated
        return b.obs, b.reward, terminated, truncated, b.info(copy=False)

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
                tuple(b.x[:, i].tolist()),
                float(b.w[1, i]),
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
