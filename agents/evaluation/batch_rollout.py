"""The batched closed loop: one driver for every simulation of many Pendubots under a policy.

:func:`run_closed_loop` advances N plants, held as :class:`Segment` s of
:class:`pendubot_env.batch.PendubotBatch` rows (the single env's kernel, so row ``i`` equals a
single-env episode from the same start), and asks the policy for all of them once per control
period. Two interfaces:

* a policy with SB3's ``predict(obs (N, 6) float32, state, episode_start, deterministic)``
  (``PolicyPredictor``): the expert, the baselines and SB3 models alike;
* a controller with the expert's float64 interface ``control(x (N, 4), w (N, 2), u1 (N,))
  -> (tau N m, u1 next, sigma)`` (``use_control=True``): the exact state instead of the
  float32 observation, for the controller studies.

Terminated rows are frozen (``freeze=True``) or keep being integrated; with ``compact=True``
(the ROA maps, where most starts fall within a second) they are dropped from the batches and
no longer asked about, with the results of frozen rows. :func:`batched_closed_loop`
is the common case (one plant, one set of starts); the ROA maps, the evaluation suites, the
training's held-out checks, the robustness sweep (several plants and signal-path
perturbations, as segments) and :func:`agents.evaluation.paper.simulate_closed_loop` all call
:func:`run_closed_loop`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.evaluation.rollout import Trajectory
from agents.policies.base import Policy, RowSelector, predict_on_rows
from agents.policies.residual import ResidualPolicy
from pendubot_env.batch import PendubotBatch
from pendubot_env.env import task_spec
from pendubot_env.integrators import DEFAULT_SUBSTEPS
from pendubot_env.reference import TERMINATION_REASONS
from pendubot_env.validation import check_int, check_positive

__all__ = [
    "MAX_SUBSTEP",
    "BatchedRollout",
    "BlockSplitPolicy",
    "ClosedLoopResult",
    "Progress",
    "RowSplitPolicy",
    "Segment",
    "batched_closed_loop",
    "policy_on_rows",
    "rollout_batches",
    "run_closed_loop",
    "start_batch",
]

#: Largest RK4 substep of :func:`batched_closed_loop` with ``substeps=None``, s: the env's
#: default substep (``dt = 0.01`` over 4 substeps), whose error stays below 1e-6 rad over
#: 2 s near upright (``tests/test_integrators.py``).
MAX_SUBSTEP = 0.0025

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BatchedRollout:
    """Result of :func:`batched_closed_loop` for N initial conditions and T steps.

    Attributes
    ----------
    dt, tau_max : float
        Control period (s) and torque limit (N m).
    terminated : ndarray of bool, shape (N,)
    termination_time : ndarray, shape (N,)
        Time of termination, s (``nan`` if the row ran to the end).
    termination_reason : ndarray of object (str), shape (N,)
    final_error : ndarray, shape (N,)
        ``q2 - w2`` at the end (at termination for terminated rows), rad.
    rms_error_tail : ndarray, shape (N,)
        RMS of ``q2 - w2`` over the last ``tail`` seconds (``nan`` for terminated rows).
    time : ndarray, shape (T + 1,) or None
    state : ndarray, shape (N, T + 1, 4) or None
        Frozen after termination. ``None`` with ``record=False``; likewise below.
    exo_state : ndarray, shape (N, T + 1, 2) or None
    torque, reward : ndarray, shape (N, T) or None
        Zero after termination.
    """

    dt: float
    tau_max: float
    terminated: NDArray[np.bool_]
    termination_time: FloatArray
    termination_reason: NDArray[Any]
    final_error: FloatArray
    rms_error_tail: FloatArray
    time: FloatArray | None = None
    state: FloatArray | None = None
    exo_state: FloatArray | None = None
    torque: FloatArray | None = None
    reward: FloatArray | None = None

    def trajectory(self, i: int) -> Trajectory:
        """Row ``i`` as an :class:`agents.evaluation.rollout.Trajectory` (cut at its
        termination)."""
        if self.state is None or self.time is None or self.exo_state is None:
            raise ValueError("trajectory() needs a rollout recorded with record=True")
        assert self.torque is not None and self.reward is not None
        t_end = self.termination_time[i]
        n = len(self.time) - 1 if np.isnan(t_end) else round(t_end / self.dt)
        return Trajectory(
            dt=self.dt,
            tau_max=self.tau_max,
            time=self.time[: n + 1],
            state=self.state[i, : n + 1],
            exo_state=self.exo_state[i, : n + 1],
            torque=self.torque[i, :n],
            reward=self.reward[i, :n],
            terminated=bool(self.terminated[i]),
            truncated=False,
            termination_reason=str(self.termination_reason[i]),
        )


class _SplitPolicy:
    """Policies on disjoint rows of one closed loop behind one ``predict``
    (:func:`~agents.policies.base.predict_on_rows`); a subclass says which rows each acts on
    now, of how many, and which policies to skip (:meth:`_routes`)."""

    policies: list[Policy]

    def _routes(self) -> tuple[Sequence[RowSelector], int, Sequence[bool] | None]:
        raise NotImplementedError

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float64], tuple[Any, ...]]:
        rows, n, skip = self._routes()
        return predict_on_rows(
            self.policies, rows, n, observation, state, episode_start, deterministic, skip=skip
        )


class RowSplitPolicy(_SplitPolicy):
    """Several policies acting on disjoint rows of one closed loop, behind one ``predict``.

    ``policies[j]`` acts on the rows ``rows[j]`` of the ``n`` rows (disjoint index arrays);
    each keeps its own recurrent state, returned as a tuple in the same order. The rows of
    one closed loop are independent, so each row gets exactly what its policy would give it
    in a loop of its own, at one loop's cost per control period. A policy whose rows have all
    terminated is no longer asked (:meth:`set_done`, which :func:`run_closed_loop` calls with
    ``freeze=True``, when their actions no longer count); its state stays as it was.
    """

    def __init__(self, policies: Sequence[Policy], rows: Sequence[NDArray[np.int64]], n: int):
        self.policies, self.rows, self.n = list(policies), list(rows), n
        self._over: list[bool] | None = None

    def set_done(self, done: NDArray[np.bool_] | None) -> None:
        """The rows whose episodes are over, shape (n,), whose actions are ignored from now
        on; None: none (every policy is asked)."""
        self._over = None if done is None else [bool(done[r].all()) for r in self.rows]

    def _routes(self) -> tuple[Sequence[RowSelector], int, Sequence[bool] | None]:
        return self.rows, self.n, self._over


def policy_on_rows(parts: Sequence[tuple[Policy, NDArray[np.int64]]], n: int) -> Policy:
    """The policies of ``parts`` (each with its rows of the ``n`` rows of one closed loop,
    disjoint) behind one ``predict``, asked once per distinct policy object for all its rows
    (its parts' rows joined in order): the policy itself when one covers every row in order,
    a residual agent's designs as one policy whose inner model is asked once
    (:meth:`~agents.policies.residual.ResidualPolicy.on_rows`), else a
    :class:`RowSplitPolicy`."""
    shared: dict[int, tuple[Policy, list[NDArray[np.int64]]]] = {}
    for pol, rows in parts:
        shared.setdefault(id(pol), (pol, []))[1].append(np.asarray(rows, dtype=np.int64))
    policies = [pol for pol, _ in shared.values()]
    row_sets = [np.concatenate(rows) for _, rows in shared.values()]
    if len(policies) == 1 and np.array_equal(row_sets[0], np.arange(n)):
        return policies[0]
    merged = ResidualPolicy.on_rows(policies, row_sets, n)
    return RowSplitPolicy(policies, row_sets, n) if merged is None else merged


class BlockSplitPolicy(_SplitPolicy):
    """Several policies on consecutive blocks of rows of one closed loop, behind one
    ``predict``: ``policies[j]`` acts on the ``sizes[j]`` rows after those of the policies
    before it, each with its own recurrent state (a tuple, in order).

    Unlike :class:`RowSplitPolicy`, the blocks shrink with the rows that a compacted loop
    (:func:`run_closed_loop` with ``compact=True``) drops: :meth:`take`. A policy whose rows
    are all gone, or all over (:meth:`set_done`, as for :class:`RowSplitPolicy`), is no
    longer asked.
    """

    def __init__(self, policies: Sequence[Policy], sizes: Sequence[int]) -> None:
        if len(policies) != len(sizes) or any(m < 1 for m in sizes):
            raise ValueError("one block of at least one row per policy")
        self.policies, self.sizes = list(policies), [int(m) for m in sizes]
        self._over: list[bool] | None = None

    def set_done(self, done: NDArray[np.bool_] | None) -> None:
        """The rows (of the blocks now) whose episodes are over, or None: as
        :meth:`RowSplitPolicy.set_done`."""
        self._over = None if done is None else [bool(done[r].all()) for r in self._blocks()]

    def _blocks(self) -> list[slice]:
        """Each policy's rows now."""
        bounds = np.cumsum([0, *self.sizes]).tolist()
        return [slice(a, b) for a, b in itertools.pairwise(bounds)]

    def _routes(self) -> tuple[Sequence[RowSelector], int, Sequence[bool] | None]:
        over = self._over or [False] * len(self.policies)
        skip = [m == 0 or o for m, o in zip(self.sizes, over, strict=True)]  # gone, or over
        return self._blocks(), sum(self.sizes), skip

    def can_take(self, state: Any) -> bool:
        """Whether every policy's state is of a form whose rows are known (``None``, arrays
        of one row per row of its block, or tuples of such)."""
        states = state if state is not None else (None,) * len(self.policies)
        return all(_rows_of(s, m) for s, m in zip(states, self.sizes, strict=True) if m)

    def take(self, state: Any, keep: NDArray[np.bool_]) -> tuple[Any, ...]:
        """Keep the rows ``keep`` (a mask of the rows now): the blocks shrink, and each
        policy's state with its block; returns the new state."""
        states = state if state is not None else (None,) * len(self.policies)
        new_states, sizes, start = [], [], 0
        for s, m in zip(states, self.sizes, strict=True):
            kept = keep[start : start + m]
            n = int(np.count_nonzero(kept))
            new_states.append(_take_rows(s, kept) if n else s)
            sizes.append(n)
            start += m
        self.sizes, self._over = sizes, None  # to be told again, of the new blocks
        return tuple(new_states)


class Progress:
    """A tqdm-like bar counting ``units`` (episodes, maps) fed with the control periods of
    a loop of ``steps``: ``update(n)`` with periods done, as :func:`run_closed_loop` calls
    it, advances ``bar`` by the units' share (whole units; all of them at the end)."""

    def __init__(self, bar: Any, units: int, steps: int) -> None:
        self.bar, self.units, self.steps = bar, units, steps
        self.done = self.shown = 0

    def update(self, n: int) -> None:
        self.done += n
        now = self.units * min(self.done, self.steps) // self.steps
        self.bar.update(now - self.shown)
        self.shown = now


@dataclass
class Segment:
    """Rows of the closed loop that share one plant, and their signal-path perturbations.

    Attributes
    ----------
    batch : PendubotBatch
        The rows, reset to their starts.
    observe : callable, optional
        ``obs (n, 6) float32 -> obs``: what the policy sees instead (e.g. measurement noise).
    actuate : callable, optional
        ``action (n,) float64 -> action``: what reaches the plant instead (delay, lag, torque
        noise, pulses), in units of ``tau_max``.
    """

    batch: PendubotBatch
    observe: Callable[[NDArray[np.float32]], NDArray[np.float32]] | None = None
    actuate: Callable[[FloatArray], FloatArray] | None = None


@dataclass(frozen=True)
class ClosedLoopResult:
    """What :func:`run_closed_loop` measured, rows in segment order.

    Attributes
    ----------
    dt : float
    steps : int
        Control periods simulated (``T``).
    terminated : ndarray of bool, shape (N,)
    termination_step : ndarray of int, shape (N,)
        Steps until termination (-1 for a row that ran to the end).
    termination_reason : ndarray of object (str), shape (N,)
    final_error : ndarray, shape (N,)
        ``q2 - w2`` at the end (at termination for frozen rows), rad.
    window_rms, window_max : ndarray, shape (N,)
        RMS and largest ``|q2 - w2|`` over the samples ``k >= window_from`` (sample ``k`` is
        the error after ``k`` steps; a frozen row repeats its last error).
    peak_torque : ndarray, shape (N,)
        Largest ``|tau|`` applied to the row (N m, after the plant's limit) over the steps it
        ran: a frozen row's steps after its termination apply none.
    state : ndarray, shape (N, T + 1, 4) or None
        The float64 states at the samples (``record=True``); frozen rows keep theirs.
    exo_state : ndarray, shape (N, T + 1, 2) or None
    torque, reward : ndarray, shape (N, T) or None
        Zero after a frozen row's termination.
    sigma : ndarray, shape (N, T) or None
        The controller's sliding variable at each control sample (``use_control=True``).
    """

    dt: float
    steps: int
    terminated: NDArray[np.bool_]
    termination_step: NDArray[np.int64]
    termination_reason: NDArray[Any]
    final_error: FloatArray
    window_rms: FloatArray
    window_max: FloatArray
    peak_torque: FloatArray
    state: FloatArray | None = None
    exo_state: FloatArray | None = None
    torque: FloatArray | None = None
    reward: FloatArray | None = None
    sigma: FloatArray | None = None


def start_batch(
    x0: Any,
    w0: Any,
    *,
    duration: float,
    dt: float = 0.01,
    params: Any = None,
    exo: Any = None,
    substeps: int | None = None,
    tau_max: float | None = None,
    task_kwargs: Mapping[str, Any] | None = None,
) -> PendubotBatch:
    """A batch of ``len(x0)`` rows of one task, started at ``x0`` (N, 4) and ``w0`` (N, 2).

    The arguments are those of :class:`pendubot_env.env.PendubotTrackEnv` (validated by
    :func:`~pendubot_env.env.task_spec`), with ``episode_duration = duration``; for
    ``substeps=None`` see :func:`batched_closed_loop`; ``task_kwargs`` are the env's other
    keywords (its reward: ``pendubot_env.ENV_KWARGS[env_id]`` for a version other than v0).
    """
    x0 = np.asarray(x0, dtype=np.float64)
    if x0.ndim != 2 or x0.shape[0] < 1:
        raise ValueError(f"x0 must have shape (N, 4), got {x0.shape}")
    n = x0.shape[0]
    if substeps is None:
        dt_checked = check_positive(dt, "dt")
        substeps = min(DEFAULT_SUBSTEPS, max(1, math.ceil(dt_checked / MAX_SUBSTEP - 1e-9)))
    config, plant, exo_p = task_spec(
        params=params,
        exo=exo,
        dt=dt,
        substeps=substeps,
        tau_max=tau_max,
        episode_duration=duration,
        **dict(task_kwargs or {}),
    )
    b = PendubotBatch(n, config, plant, exo_p)
    # x0 and w0 override every value the five uniforms of a random start would give, so no
    # generator is made (a closed loop never resets a row; seeding each row cost more than
    # the start itself for a map's 1681 rows)
    b.start_rows(
        np.arange(n),
        np.zeros((n, 5)),
        config.check_start_state(x0, (n,), "x0"),
        config.check_exo_state(w0, (n,), "w0"),
    )
    return b


def run_closed_loop(
    policy: Any,
    segments: Sequence[Segment],
    steps: int,
    *,
    use_control: bool = False,
    freeze: bool = True,
    record: bool = True,
    window_from: int = 0,
    deterministic: bool = True,
    progress: Any = None,
    compact: bool = False,
) -> ClosedLoopResult:
    """Simulate the rows of ``segments`` in lock step under one policy for ``steps`` periods.

    Parameters
    ----------
    policy
        SB3's ``predict`` protocol, or with ``use_control=True`` the expert's
        ``control(x, w, u1) -> (tau, u1, sigma)`` (float64 state, torque in N m).
    segments : sequence of Segment
        All with the same ``dt``; the policy sees their rows concatenated.
    steps : int
        Control periods (>= 1).
    freeze : bool
        Keep a terminated row's state, observation and error from its termination on, with
        torque and reward 0 (the episode is over); False keeps integrating it.
    record : bool
        Keep the time series (False: only the summary, for large maps).
    window_from : int
        First sample of the error window (see :class:`ClosedLoopResult`).
    progress : tqdm-like, optional
        ``update(n)`` is called with the steps done.
    compact : bool
        Stop simulating terminated rows, and asking the policy about them, once they are a
        quarter of the rows still simulated (each time: the rows left are taken into smaller
        batches, :meth:`~pendubot_env.batch.PendubotBatch.take`, and the policy's recurrent
        state with them). Their results are those of frozen rows: every row's own
        computation is unchanged, so rows whose policy acts on each row alone, whatever the
        other rows of the call, get the same results to the bit (the controllers; an SB3
        network's matrix products round by their position in the batch, at the level of
        float32 rounding, as between maps of two sizes). Needs ``record=False``,
        ``freeze=True``, a ``predict`` policy, segments without ``observe``/``actuate``, and
        a policy whose rows are independent and not tied to their places (not a
        :class:`RowSplitPolicy`); a recurrent state other than ``None`` or arrays
        (or tuples of arrays) of one row per batch row along their first axis, at most 2-D,
        is not cut, and then every row is simulated to the end as without ``compact``.
    """
    steps = check_int(steps, "steps")
    if compact and (record or use_control or not freeze):
        raise ValueError("compact=True needs record=False, freeze=True and a predict policy")
    if compact and any(seg.observe is not None or seg.actuate is not None for seg in segments):
        raise ValueError("compact=True needs segments without observe/actuate")
    if compact and isinstance(policy, RowSplitPolicy):
        raise ValueError("compact=True cannot cut a RowSplitPolicy (its rows are fixed)")
    rows = _Rows(segments, steps, window_from)
    rec = _Recording(rows, steps, sigma=use_control) if record else None
    if rec is None:  # recorded, the torques give the peak at the end
        rows.peak = np.zeros(rows.n)
    act = (
        _control_actions(policy, rows, rec)
        if use_control
        else _Predict(policy, rows, deterministic, freeze)
    )
    k = 0
    for k in range(steps):
        rows.step(act(k), freeze)
        rows.measure(k)
        if rec is not None:
            rec.sample(rows, k)
        if progress is not None and (k + 1) % 100 == 0:
            progress.update(100)
        if freeze and rows.done.all():  # the rest would only repeat the frozen rows
            break
        if compact and rows.worth_compacting():
            assert isinstance(act, _Predict)
            compact = act.can_take()  # a state of a form whose rows are not known: never
            if compact:
                act.take(rows.compact())
    if progress is not None:
        progress.update(steps - (k + 1) // 100 * 100)
    if rec is not None and k + 1 < steps:  # stopped early: the frozen rows' samples repeat
        rec.hold(k)
    return rows.result(rec)


class _Rows:
    """The rows of :func:`run_closed_loop`'s segments, concatenated in segment order: what
    the loop reads from them, how it steps them, and what it measures on them (the error
    window's sums, the terminations).

    The measures are of all ``n`` rows; the segments simulated are those of the rows
    :attr:`live` (all of them until :meth:`compact` drops the terminated ones), whose
    frozen values are kept here."""

    def __init__(self, segments: Sequence[Segment], steps: int, window_from: int) -> None:
        if not segments:
            raise ValueError("segments must not be empty")
        dts = {seg.batch.config.dt for seg in segments}
        if len(dts) != 1:
            raise ValueError(f"segments must share one dt, got {sorted(dts)}")
        self.dt = dts.pop()
        self.segments, self.steps, self.window_from = segments, steps, window_from
        sizes = [seg.batch.num_envs for seg in segments]
        bounds = np.cumsum([0, *sizes])
        self.rows = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        n = self.n = int(bounds[-1])
        self.err = self.gather(lambda b: b.tracking_error.copy())
        self.sq, self.mx, self.cnt = np.zeros(n), np.zeros(n), 0
        self.peak: FloatArray | None = None  # with record=False: the largest |tau| so far
        if window_from <= 0:
            self._add_to_window()
        self.done = np.zeros(n, dtype=np.bool_)
        self.n_done = 0
        self.live: NDArray[np.int64] | None = None  # the rows simulated; None: all
        self.t_done = np.full(n, -1, dtype=np.int64)
        self.code = np.zeros(n, dtype=np.int64)
        self.tau_max = self.gather(lambda b: np.full(b.num_envs, b.params.tau_max))

    def gather(self, get: Callable[[PendubotBatch], Any], axis: int = 0) -> Any:
        """``get`` of every segment's batch, concatenated."""
        return np.concatenate([get(seg.batch) for seg in self.segments], axis=axis)

    def simulated(self, values: Any) -> Any:
        """``values`` (of the ``n`` rows) of the rows simulated."""
        return values if self.live is None else values[self.live]

    def step(self, action: FloatArray, freeze: bool) -> None:
        """One control period of every simulated plant under ``action`` (in units of
        ``tau_max``), through each segment's ``actuate``; a frozen row gets 0 (with
        ``freeze``)."""
        done = self.simulated(self.done)
        if freeze:
            action[done] = 0.0  # whatever the policy made of a frozen row's last state
        if not np.all(np.isfinite(action)):
            raise ValueError("the policy returned a non-finite action for a running episode")
        for seg, r in zip(self.segments, self.rows, strict=True):
            b, a = seg.batch, action[r].copy()
            if seg.actuate is not None:
                a = seg.actuate(a)
            b.step(a, frozen=done[r] if freeze else None)

    def measure(self, k: int) -> None:
        """The error after step ``k``, the rows it terminated, and the error window's sums."""
        err = self.gather(lambda b: b.tracking_error.copy())
        codes = self.gather(lambda b: b.code)
        if self.live is None:
            self.err = err
        else:  # the rows dropped keep their frozen error, and terminate no more
            self.err[self.live] = err
            codes, live_codes = np.zeros(self.n, dtype=codes.dtype), codes
            codes[self.live] = live_codes
        new = (codes != 0) & ~self.done
        if new.any():
            self.n_done += int(np.count_nonzero(new))
            self.code[new] = codes[new]
            self.t_done[new] = k + 1
            self.done |= new
        if k + 1 >= self.window_from:
            self._add_to_window()
        if self.peak is not None:
            tau = np.abs(self.gather(lambda b: b.tau))
            if self.live is None:
                np.maximum(self.peak, tau, out=self.peak)
            else:
                self.peak[self.live] = np.maximum(self.peak[self.live], tau)

    def worth_compacting(self) -> bool:
        """Whether the terminated rows are a quarter or more of the rows simulated."""
        return int(np.count_nonzero(self.simulated(self.done))) * 4 >= self.n_simulated

    @property
    def n_simulated(self) -> int:
        """How many rows are simulated."""
        return self.n if self.live is None else int(self.live.size)

    def compact(self) -> NDArray[np.bool_]:
        """Take the simulated rows that have not terminated into new batches (segments
        left empty are dropped); returns which of the simulated rows were kept."""
        keep = ~self.simulated(self.done)
        segments, bounds = [], [0]
        for seg, r in zip(self.segments, self.rows, strict=True):
            kept = np.flatnonzero(keep[r])
            if kept.size:
                b = seg.batch
                segments.append(Segment(b if kept.size == b.num_envs else b.take(kept)))
                bounds.append(bounds[-1] + kept.size)
        self.segments = segments
        self.rows = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        if self.live is None:
            self.live, self.err = np.arange(self.n), self.err.copy()  # err: written per row now
        self.live = self.live[keep]
        return keep

    def _add_to_window(self) -> None:
        err = self.err
        self.sq += err * err
        self.mx = np.maximum(self.mx, np.abs(err))
        self.cnt += 1

    def result(self, rec: _Recording | None) -> ClosedLoopResult:
        """What the loop measured (and recorded)."""
        rms = np.sqrt(self.sq / max(self.cnt, 1))
        reasons = np.array(TERMINATION_REASONS, dtype=object)[self.code]
        if rec is None:
            assert self.peak is not None
            peak = self.peak
        else:
            peak = np.abs(rec.torques).max(axis=1, initial=0.0)
        summary = (
            self.dt, self.steps, self.done, self.t_done, reasons, self.err, rms, self.mx, peak
        )  # fmt: skip
        if rec is None:
            return ClosedLoopResult(*summary)
        return ClosedLoopResult(
            *summary, rec.states, rec.exos, rec.torques, rec.rewards, rec.sigmas
        )


class _Recording:
    """The time series of a closed loop run with ``record=True``: the states at the samples,
    the torques and rewards of the steps, and the controller's sliding variable
    (``sigma``, with ``use_control=True``)."""

    def __init__(self, rows: _Rows, steps: int, *, sigma: bool) -> None:
        n = rows.n
        self.states = np.empty((n, steps + 1, 4))
        self.exos = np.empty((n, steps + 1, 2))
        self.torques = np.zeros((n, steps))
        self.rewards = np.zeros((n, steps))
        self.states[:, 0] = rows.gather(lambda b: b.s[:4].T)
        self.exos[:, 0] = rows.gather(lambda b: b.exo_state.T)
        self.sigmas = np.zeros((n, steps)) if sigma else None

    def sample(self, rows: _Rows, k: int) -> None:
        """Step ``k``'s torques and rewards, and the states after it."""
        self.states[:, k + 1] = rows.gather(lambda b: b.s[:4].T)
        self.exos[:, k + 1] = rows.gather(lambda b: b.exo_state.T)
        self.torques[:, k] = rows.gather(lambda b: b.tau)
        self.rewards[:, k] = rows.gather(lambda b: b.reward)

    def hold(self, k: int) -> None:
        """After a stop at step ``k``: the states of the samples left repeat the last."""
        self.states[:, k + 2 :] = self.states[:, k + 1 : k + 2]
        self.exos[:, k + 2 :] = self.exos[:, k + 1 : k + 2]


class _Predict:
    """``step -> actions`` of SB3's ``predict`` on the simulated rows' observations (each
    segment's ``observe`` applied), the recurrent state carried from step to step and cut
    with the rows (:meth:`take`)."""

    def __init__(self, policy: Any, rows: _Rows, deterministic: bool, freeze: bool) -> None:
        self.policy, self.rows, self.deterministic = policy, rows, deterministic
        # a split policy is told which rows are over, when their actions no longer count
        split = isinstance(policy, (RowSplitPolicy, BlockSplitPolicy))
        self.set_done = policy.set_done if split else None
        if self.set_done is not None:
            self.set_done(rows.done if freeze else None)
        self.freeze, self.told = freeze, 0  # the terminations it was told of
        self.state: Any = None
        self.episode_start = np.ones(rows.n, dtype=np.bool_)
        self.obs = np.empty((rows.n, 6), dtype=np.float32)

    def __call__(self, k: int) -> FloatArray:
        rows, obs = self.rows, self.obs
        n = obs.shape[0]
        if self.set_done is not None and self.freeze and rows.n_done != self.told:
            self.set_done(rows.simulated(rows.done))
            self.told = rows.n_done
        for seg, r in zip(rows.segments, rows.rows, strict=True):
            o = seg.batch.obs
            obs[r] = o if seg.observe is None else seg.observe(o)
        a, self.state = self.policy.predict(
            obs, state=self.state, episode_start=self.episode_start,
            deterministic=self.deterministic,
        )  # fmt: skip
        self.episode_start = np.zeros(n, dtype=np.bool_)
        return np.array(a, dtype=np.float64).reshape(n)

    def can_take(self) -> bool:
        """Whether the state is of a form whose rows are known (:func:`_rows_of`; a
        :class:`BlockSplitPolicy` knows its own)."""
        if isinstance(self.policy, BlockSplitPolicy):
            return self.policy.can_take(self.state)
        return _rows_of(self.state, self.rows.n_simulated)

    def take(self, keep: NDArray[np.bool_]) -> None:
        """Keep the state of the rows ``keep`` (a mask of the rows simulated until now)."""
        if isinstance(self.policy, BlockSplitPolicy):
            self.state = self.policy.take(self.state, keep)
            self.told = -1  # its blocks changed: tell it again which rows are over
        else:
            self.state = _take_rows(self.state, keep)
        n = int(np.count_nonzero(keep))
        self.episode_start = np.zeros(n, dtype=np.bool_)
        self.obs = np.empty((n, 6), dtype=np.float32)


def _rows_of(state: Any, n: int) -> bool:
    """Whether ``state`` is ``None``, or an array of one row per batch row along its first
    axis (at most 2-D: an LSTM's (layers, N, hidden) is not), or a tuple or list of such."""
    if state is None:
        return True
    if isinstance(state, np.ndarray):
        return 1 <= state.ndim <= 2 and state.shape[0] == n
    if type(state) in (tuple, list):
        return all(_rows_of(s, n) for s in state)
    return False


def _take_rows(state: Any, keep: NDArray[np.bool_]) -> Any:
    """The rows ``keep`` of a state for which :func:`_rows_of` holds."""
    if state is None:
        return None
    if isinstance(state, np.ndarray):
        return state[keep]
    return type(state)(_take_rows(s, keep) for s in state)


def _control_actions(
    policy: Any, rows: _Rows, rec: _Recording | None
) -> Callable[[int], FloatArray]:
    """``step -> actions`` of the expert's ``control`` on the exact states (the torque in
    units of ``tau_max``), its ``u1`` carried from step to step and its ``sigma`` recorded."""
    n = rows.n
    u1 = np.zeros(n)
    sigmas = rec.sigmas if rec is not None else None

    def act(k: int) -> FloatArray:
        nonlocal u1
        x = rows.gather(lambda b: b.s[:4].T)
        w = rows.gather(lambda b: b.exo_state.T)
        tau, u1, sigma = policy.control(x, w, u1)
        action = np.asarray(tau, dtype=np.float64).reshape(n) / rows.tau_max
        if sigmas is not None:
            sigmas[:, k] = sigma
        return action

    return act


def batched_closed_loop(
    policy: Policy,
    x0: Any,
    w0: Any,
    *,
    duration: float,
    dt: float = 0.01,
    params: Any = None,
    exo: Any = None,
    substeps: int | None = None,
    tau_max: float | None = None,
    deterministic: bool = True,
    record: bool = True,
    tail: float = 5.0,
    task_kwargs: Mapping[str, Any] | None = None,
) -> BatchedRollout:
    """Simulate N closed loops at once.

    Parameters
    ----------
    policy : Policy
        ``predict(obs (N, 6) float32, state, episode_start (N,) bool, deterministic)``
        returning actions of shape (N, 1) in [-1, 1] and the new recurrent state.
    x0 : array_like, shape (N, 4)
        Initial plant states (inside the non-terminal region).
    w0 : array_like, shape (N, 2)
        Initial exosystem states.
    duration : float
        Simulated time, s; ``round(duration / dt)`` steps.
    dt, params, exo, tau_max
        As for :class:`pendubot_env.env.PendubotTrackEnv` (validated there).
    substeps : int or None
        RK4 substeps per control period. ``None`` (the default) takes
        ``min(4, ceil(dt / MAX_SUBSTEP))``: the env's default 4 for ``dt >= 0.01``, and
        fewer for a shorter period, whose substeps are then still no longer than 2.5 ms
        (1 at ``dt = 0.001``; see ``docs/performance.md`` for the accuracy). Pass
        ``substeps=4`` to reproduce an env built with its defaults at any ``dt``.
    record : bool
        Keep the time series; False keeps only the summary (for region-of-attraction maps).
    tail : float
        Window of :class:`BatchedRollout`'s ``rms_error_tail``, s.
    task_kwargs : mapping or None
        The env's other keywords, validated as the env does: its reward (``tracking_scale``,
        ``posture_gate``, ...; ``pendubot_env.ENV_KWARGS[env_id]`` for the rewards of a
        version other than v0, which None gives).
    """
    b = start_batch(
        x0,
        w0,
        duration=duration,
        dt=dt,
        params=params,
        exo=exo,
        substeps=substeps,
        tau_max=tau_max,
        task_kwargs=task_kwargs,
    )
    return rollout_batches(policy, [b], deterministic=deterministic, record=record, tail=tail)


def rollout_batches(
    policy: Policy,
    batches: Sequence[PendubotBatch],
    *,
    deterministic: bool = True,
    record: bool = True,
    tail: float = 5.0,
    progress: Any = None,
) -> BatchedRollout:
    """The rows of ``batches`` (from :func:`start_batch`, one task each, the same ``dt`` and
    episode length) in one closed loop, as :func:`batched_closed_loop` runs one batch; the
    rollout's rows are the batches' rows in order (``progress``: as for
    :func:`run_closed_loop`)."""
    b = batches[0]
    steps = b.config.max_episode_steps
    k_tail = max(1, min(steps, round(tail / b.config.dt)))
    res = run_closed_loop(
        policy,
        [Segment(x) for x in batches],
        steps,
        record=record,
        window_from=steps - k_tail + 1,
        deterministic=deterministic,
        progress=progress,
    )
    t_done = np.where(res.terminated, res.termination_step * b.config.dt, np.nan)
    rms = np.where(res.terminated, np.nan, res.window_rms)
    summary = (b.config.dt, b.params.tau_max, res.terminated, t_done, res.termination_reason)
    if not record:
        return BatchedRollout(*summary, res.final_error, rms)
    time = np.arange(steps + 1, dtype=np.float64) * b.config.dt
    return BatchedRollout(
        *summary, res.final_error, rms, time, res.state, res.exo_state, res.torque, res.reward
    )
