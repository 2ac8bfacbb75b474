"""``N`` tracking tasks advanced together by the compiled kernel: the core of every fast path.

:class:`PendubotBatch` holds the state of ``N`` episodes of one task
(:class:`~pendubot_env.config.TaskConfig`, plant and exosystem) and steps them with the
kernels of :mod:`pendubot_env._kernels.task`, which implement
:func:`pendubot_env.reference.step` row by row. It has no autoreset policy and no Gymnasium:
the single env (a batch of one), the Gymnasium vector env (next-step autoreset), the SB3
``VecEnv`` (same-step autoreset) and the batched closed-loop driver are thin layers over it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pendubot_env import reference
from pendubot_env._kernels import task as _task
from pendubot_env._kernels.pcg64 import load_states, store_states
from pendubot_env.config import HALF_PI, REWARD_FIELDS, TaskConfig
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.reference import TERMINATION_REASONS
from pendubot_env.validation import check_int

__all__ = ["INFO_KEYS", "SINGLE_OUT", "SINGLE_STATE", "PendubotBatch", "integrate"]

#: The keys of the env's ``info``, in order.
INFO_KEYS = ("state", "exo_state", *_task.OUT_INFO, "termination_reason")
#: Where :meth:`PendubotBatch.step_single`'s values are: the state's four, then the rows of
#: ``out`` (``OUT_*``), shifted by 4.
SINGLE_STATE = slice(0, 4)
SINGLE_OUT = 4
_REASONS = np.array(TERMINATION_REASONS, dtype=object)
_EMPTY_REASONS = np.full(1 << 16, "", dtype=object)  # copied: cheaper than filling
# the outputs of a frozen row's step: no torque, no reward
# the outputs of a frozen row's step: no torque, no reward (nor any of its terms)
_FROZEN_ZERO = [_task.OUT_TORQUE, _task.OUT_REWARD] + [
    row for key, row in _task.OUT_INFO.items() if key.startswith("reward_")
]


def integrate(
    x: NDArray[np.float64], tau: NDArray[np.float64], rec: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``substeps`` RK4 steps of the columns ``x[:4]`` under ``tau`` (N m), shape (N, 4).

    The branch-free kernel, and the checked one for the rows it could not do (compiled on
    the first such row).
    """
    y, bad = _task.batch_integrate(x, tau, rec)
    if bad:
        rows = np.flatnonzero(~np.isfinite(y.sum(axis=1)))
        _task.batch_integrate_checked(rows, x, tau, rec, y)
    return y


class PendubotBatch:
    """``num_envs`` independent episodes of one tracking task.

    Parameters
    ----------
    num_envs : int
        Number of rows (>= 1).
    config : TaskConfig
    params : PendubotParams
        The plant of every row (its ``tau_max`` is the torque limit).
    exo : ExosystemParams

    Attributes
    ----------
    s : ndarray, shape (6, N)
        Per column: the plant state ``q1, q2, dq1, dq2`` and the exosystem's start
        ``w1(0), w2(0)`` of the episode.
    k : ndarray of int64, shape (N,)
        Steps since each row's reset.
    obs : ndarray of float32, shape (N, 6)
        The current observations (a new array after every step or reset).
    out : ndarray, shape (OUT_SIZE, N)
        The last step's outputs (rows: :mod:`pendubot_env._kernels.task`'s ``OUT_*``); a new
        array after every step or reset, so arrays handed out are never overwritten.

    Notes
    -----
    Each row owns a ``numpy.random.Generator`` (as a ``SyncVectorEnv`` sub-env does); the
    kernels advance a mirror of their ``PCG64`` states, which :attr:`generators` writes back.
    """

    def __init__(
        self,
        num_envs: int,
        config: TaskConfig,
        params: PendubotParams,
        exo: ExosystemParams,
    ) -> None:
        n = self.num_envs = check_int(num_envs, "num_envs")
        if not isinstance(config, TaskConfig):
            raise TypeError(f"config must be a TaskConfig, got {type(config).__name__}")
        self.config = config
        self.set_task(params, exo)
        self.s = np.zeros((6, n))
        self.s[0] = HALF_PI
        self.s[5] = exo.amplitude
        self.k = np.zeros(n, dtype=np.int64)
        self._rng = np.zeros((n, 4), dtype=np.uint64)
        self._generators: list[np.random.Generator | None] = [None] * n
        self._unseeded = n  # rows without a generator yet
        self._rng_dirty = False
        self.seeds: list[int | None] = [None] * n
        self._no_reset = np.zeros(n, dtype=np.bool_)
        self._all_rows = np.arange(n)
        self.obs = np.zeros((n, 6), dtype=np.float32)
        self.out = np.zeros((_task.OUT_SIZE, n))

    def set_task(self, params: PendubotParams, exo: ExosystemParams) -> None:
        """The plant and exosystem of the next steps (the rows' states are kept)."""
        self._rec = self.config.kernel_record(params, exo)
        self.params, self.exo = params, exo

    def set_config(self, config: TaskConfig) -> None:
        """The task settings of the next steps, which may differ from the current ones in the
        reward's fields (:data:`~pendubot_env.config.REWARD_FIELDS`) only, so that the rows'
        states, step counts and observations stay valid.

        Raises
        ------
        TypeError
            ``config`` is not a :class:`~pendubot_env.config.TaskConfig`.
        ValueError
            A field other than the reward's differs, naming it.
        """
        if not isinstance(config, TaskConfig):
            raise TypeError(f"config must be a TaskConfig, got {type(config).__name__}")
        old = self.config
        changed = [
            f.name
            for f in fields(TaskConfig)
            if f.name not in REWARD_FIELDS and getattr(config, f.name) != getattr(old, f.name)
        ]
        if changed:
            raise ValueError(
                f"only the reward's fields can change in a running batch; {changed} differ"
            )
        self.config = config
        self.set_task(self.params, self.exo)

    def take(self, rows: NDArray[np.int64]) -> PendubotBatch:
        """A batch of the rows ``rows`` of this one (distinct indices, in the new order), each
        as it is now: state, step count, observation, last outputs and generator.

        The task's kernels treat every row alone, so a row steps in the new batch exactly as
        it would have here. The generators move with their rows (the same objects): step
        only one of the two batches from then on.
        """
        rows = np.asarray(rows, dtype=np.int64)
        if rows.ndim != 1 or rows.size == 0 or np.unique(rows).size != rows.size:
            raise ValueError("rows must be a non-empty 1-D array of distinct row indices")
        if rows.min() < 0 or rows.max() >= self.num_envs:
            raise ValueError(
                f"rows must lie in [0, {self.num_envs}), got {rows.min()}..{rows.max()}"
            )
        gens = self.generators  # brought up to date: the new batch starts from them
        b = PendubotBatch(rows.size, self.config, self.params, self.exo)
        b.s, b.k, b.obs, b.out = self.s[:, rows], self.k[rows], self.obs[rows], self.out[:, rows]
        b._rng = self._rng[rows]
        b._generators = [gens[i] for i in rows.tolist()]
        b._unseeded = sum(g is None for g in b._generators)
        b.seeds = [self.seeds[i] for i in rows.tolist()]
        return b

    # ------------------------------------------------------------------ seeding
    @property
    def generators(self) -> list[np.random.Generator | None]:
        """Each row's generator (``None`` before its first reset), brought up to date."""
        if self._rng_dirty:
            rows = [i for i, g in enumerate(self._generators) if g is not None]
            store_states(self._generators, rows, self._rng)  # type: ignore[arg-type]
            self._rng_dirty = False
        return self._generators

    def seed_rows(self, rows: NDArray[np.int64], seeds: Sequence[int | None]) -> None:
        """Give each row in ``rows`` a generator as ``Env.reset(seed=...)`` does: a new one
        for an int seed, and for ``None`` a fresh random one only if it has none yet."""
        gens = self.generators
        new = []
        for i, seed in zip(np.asarray(rows).tolist(), seeds, strict=True):
            if seed is not None or gens[i] is None:
                self._unseeded -= gens[i] is None
                # as gymnasium.utils.seeding.np_random: PCG64 from a SeedSequence
                seq = np.random.SeedSequence(seed)
                gens[i] = np.random.Generator(np.random.PCG64(seq))
                self.seeds[i] = int(seq.entropy)  # type: ignore[arg-type]
                new.append(i)
        load_states(gens, new, self._rng)  # type: ignore[arg-type]

    # ------------------------------------------------------------------ reset / step
    def reset_rows(
        self,
        rows: NDArray[np.int64],
        state: NDArray[np.float64] | None = None,
        exo_state: NDArray[np.float64] | None = None,
    ) -> None:
        """New episodes in ``rows``: five uniforms from each row's generator.

        ``state`` (len(rows), 4) and ``exo_state`` (len(rows), 2), already checked
        (:meth:`TaskConfig.check_start_state`), override the random start; the uniforms
        are drawn all the same, as by the single env.
        """
        rows = np.asarray(rows, dtype=np.int64)
        self.start_rows(rows, self._draw(rows), state, exo_state)

    def start_rows(
        self,
        rows: NDArray[np.int64],
        uniforms: NDArray[np.float64],
        state: NDArray[np.float64] | None = None,
        exo_state: NDArray[np.float64] | None = None,
    ) -> None:
        """:meth:`reset_rows` with the five uniforms per row given (len(rows), 5).

        The start and the outputs of the reset are those of :mod:`pendubot_env.reference`
        (its ``initial`` and ``observation``), computed here in numpy.
        """
        rows = np.asarray(rows, dtype=np.int64)
        self._start(rows, uniforms)
        if state is not None:
            self.s[:4, rows] = np.asarray(state).T
        if exo_state is not None:
            self.s[4:, rows] = np.asarray(exo_state).T
        self.k[rows] = 0
        x, w0 = self.s[:4, rows].T, self.s[4:, rows].T
        self.obs, self.out = self.obs.copy(), self.out.copy()  # keep handed-out arrays
        start = reference.TaskState(x, w0, self.k[rows])
        self.obs[rows] = reference.observation(start, self.config, self.exo)
        self.out[:, rows] = 0.0
        self.out[_task.OUT_W1, rows], self.out[_task.OUT_W2, rows] = w0[:, 0], w0[:, 1]
        self.out[_task.OUT_ERROR, rows] = x[:, 1] - w0[:, 1]

    def _start(self, rows: NDArray[np.int64], uniforms: NDArray[np.float64]) -> None:
        # reference.initial in the columns rows of s, compiled
        _task.batch_start(rows, np.ascontiguousarray(uniforms, dtype=np.float64), self._rec, self.s)

    def reset_single(
        self, uniforms: NDArray[np.float64]
    ) -> tuple[NDArray[np.float32], tuple[float, ...]]:
        """:meth:`start_rows` of a batch of one row from its five uniforms (1, 5): the single
        env's random reset. The start by the compiled ``batch_start``, the outputs by the row
        finish of a resetting row (those of an autoreset). Returns what :meth:`step_single`
        does; like it, writes :attr:`out` in place and leaves :attr:`obs` as it was."""
        _task.batch_start(self._all_rows, uniforms, self._rec, self.s)
        obs = np.empty((1, 6), dtype=np.float32)
        x = tuple(self.s[:4, 0].tolist())
        _task.finish_row(self.s, self.k, self._rec, 0, x, 0.0, 0.0, True, obs, self.out)
        return obs[0], (*x, *self.out[:, 0].tolist())

    def _draw(self, rows: NDArray[np.int64]) -> NDArray[np.float64]:
        # five uniforms per row from its generator (seeded on first use); the generators
        # objects are brought up to date lazily, by the generators property
        if self._unseeded:
            gens = self._generators
            unseeded = [i for i in rows.tolist() if gens[i] is None]
            if unseeded:
                self.seed_rows(np.array(unseeded, dtype=np.int64), [None] * len(unseeded))
        self._rng_dirty = True
        return _task.draw_uniforms(rows, self._rng)

    def check_actions(self, actions: Any) -> NDArray[np.float64]:
        """The actions as a new float64 array of shape (N,); ``ValueError`` if invalid.

        ``actions`` must have shape (N, 1) (as the vector env's action space) and be finite.
        """
        try:
            a = np.array(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"actions must be a float array of shape ({self.num_envs}, 1)"
            ) from None
        if a.shape != (self.num_envs, 1):
            raise ValueError(f"actions must have shape ({self.num_envs}, 1), got shape {a.shape}")
        a = a.reshape(self.num_envs)
        if not np.isfinite(a).all():
            raise ValueError("actions must be finite (no NaN or inf)")
        return a

    def step(
        self,
        actions: NDArray[np.float64],
        resetting: NDArray[np.bool_] | None = None,
        frozen: NDArray[np.bool_] | None = None,
    ) -> None:
        """One control period of every row; rows in ``resetting`` start a new episode instead.

        ``actions`` (N,) is the output of :meth:`check_actions`. A resetting row draws its
        start from its generator and ignores its action (Gymnasium's next-step autoreset).
        Rows in ``frozen`` (an episode that is over, for the closed-loop driver) keep their
        state, step count, observation and tracking error, with torque and reward 0.
        """
        if frozen is not None and frozen.any():
            # whole-array copies and masked writes: cheaper than gathering and scattering
            # the frozen columns for the batches of a closed loop (tens to thousands of rows)
            keep_s, keep_k, keep_obs = self.s.copy(), self.k.copy(), self.obs
            keep_out = self.out.copy()
            keep_out[_FROZEN_ZERO] = 0.0
            self.step(actions, resetting)
            np.copyto(self.s, keep_s, where=frozen)
            np.copyto(self.k, keep_k, where=frozen)
            np.copyto(self.obs, keep_obs, where=frozen[:, None])
            np.copyto(self.out, keep_out, where=frozen)
            return
        if resetting is None:
            resetting = self._no_reset
        elif resetting.any():  # next-step autoreset: the new starts, then the step
            rows = np.flatnonzero(resetting)
            self._start(rows, self._draw(rows))
        act = np.empty((2, self.num_envs))  # the clipped actions and the torques, N m
        np.clip(actions, -1.0, 1.0, out=act[0])
        np.multiply(act[0], self.params.tau_max, out=act[1])
        act[1, resetting] = 0.0
        y = integrate(self.s, act[1], self._rec)
        n = self.num_envs
        self.obs = np.empty((n, 6), dtype=np.float32)
        self.out = np.empty((_task.OUT_SIZE, n))
        _task.batch_finish(self.s, self.k, self._rec, y, act, resetting, self.obs, self.out)

    def step_single(self, action: float) -> tuple[NDArray[np.float32], tuple[float, ...]]:
        """:meth:`step` of a batch of one row in one compiled call: the single env's path.

        Parameters
        ----------
        action : float
            The row's action, finite (checked by the caller), unclipped.

        Returns
        -------
        obs : ndarray of float32, shape (6,)
            The observation after the step, a new array.
        values : tuple of float
            The state after the step and the outputs: ``(q1, q2, dq1, dq2, *out[:, 0])``
            (the state at :data:`SINGLE_STATE`, output row ``OUT_*`` at ``OUT_* +``
            :data:`SINGLE_OUT`).

        Notes
        -----
        Unlike :meth:`step`, this writes :attr:`out` in place and leaves :attr:`obs` as it
        was, so that a step allocates nothing but the observation it returns: the single
        env, its one caller, hands out no view of either. The step is
        :func:`pendubot_env._kernels.task.single_step`, the batch kernels' functions for
        one row, so it equals row ``i`` of :meth:`step`; a step beyond the branch-free range
        is done again by ``single_step_checked``, as :meth:`step` recomputes such a row.
        """
        obs = np.empty(6, dtype=np.float32)
        values = _task.single_step(self.s, self.k, self._rec, action, obs, self.out)
        if values[0] != values[0]:  # NaN: beyond the branch-free range, the rare case
            values = _task.single_step_checked(self.s, self.k, self._rec, action, obs, self.out)
        return obs, values

    # ------------------------------------------------------------------ outputs
    @property
    def reward(self) -> NDArray[np.float64]:
        """Rewards of the last step (a view of :attr:`out`)."""
        return self.out[_task.OUT_REWARD]

    @property
    def tau(self) -> NDArray[np.float64]:
        """Torques applied over the last step, N m (a view of :attr:`out`)."""
        return self.out[_task.OUT_TORQUE]

    @property
    def code(self) -> NDArray[np.int8]:
        """Termination codes of the last step (index into ``TERMINATION_REASONS``)."""
        return self.out[_task.OUT_CODE].astype(np.int8)

    @property
    def terminated(self) -> NDArray[np.bool_]:
        """Termination flags of the last step (a new array)."""
        return self.out[_task.OUT_CODE] != 0.0

    @property
    def truncated(self) -> NDArray[np.bool_]:
        """Truncation flags of the last step (a new array)."""
        return self.out[_task.OUT_TRUNCATED] != 0.0

    @property
    def exo_state(self) -> NDArray[np.float64]:
        """The exosystem state now, shape (2, N) (a view of :attr:`out`)."""
        return self.out[_task.OUT_W1 : _task.OUT_W2 + 1]

    @property
    def tracking_error(self) -> NDArray[np.float64]:
        """``q2 - w2`` after the last step, rad (a view of :attr:`out`)."""
        return self.out[_task.OUT_ERROR]

    def info_row(self, i: int) -> dict[str, Any]:
        """The single env's ``info`` of row ``i``: float64 copies and Python floats."""
        out = self.out[:, i]
        info: dict[str, Any] = {
            "state": self.s[:4, i].copy(),
            "exo_state": out[_task.OUT_W1 : _task.OUT_W2 + 1].copy(),
        }
        for key, row in _task.OUT_INFO.items():
            info[key] = float(out[row])
        info["termination_reason"] = TERMINATION_REASONS[int(out[_task.OUT_CODE])]
        return info

    def info(self, mask: NDArray[np.bool_] | None = None) -> dict[str, Any]:
        """The single env's info keys as arrays, with ``SyncVectorEnv``'s ``_key`` masks.

        Rows outside ``mask`` hold zeros (``None`` for ``termination_reason``). The arrays
        are the caller's: views of this step's :attr:`out` (a new array at every step) or
        new arrays, never changed by a later step.
        """
        out = self.out if mask is None else self.out.copy()
        n = self.num_envs
        info: dict[str, Any] = {
            "state": self.s[:4].T.copy(),
            "exo_state": out[_task.OUT_W1 : _task.OUT_W2 + 1].T,  # a view, (N, 2)
        }
        for key, row in _task.OUT_INFO.items():
            info[key] = out[row]
        reasons = _EMPTY_REASONS[:n].copy() if n <= _EMPTY_REASONS.size else np.full(n, "", object)
        done = np.flatnonzero(out[_task.OUT_CODE])
        if done.size:
            reasons[done] = _REASONS[out[_task.OUT_CODE, done].astype(np.intp)]
        info["termination_reason"] = reasons
        full = mask is None or bool(mask.all())
        if not full:
            assert mask is not None
            off = ~mask
            for key in INFO_KEYS:
                info[key][off] = None if key == "termination_reason" else 0
        masks = np.empty((len(INFO_KEYS), n), dtype=np.bool_)
        masks[:] = True if full else mask
        for key, m in zip(INFO_KEYS, masks, strict=True):
            info[f"_{key}"] = m
        return info
