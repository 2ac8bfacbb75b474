"""Closed loops of a batch of Pendubots under one vectorised policy, on the batched kernel.

:func:`batched_closed_loop` advances N plants with :class:`pendubot_env.vector.PendubotBatch`
(the single env's kernels, so row ``i`` equals a single-env rollout from the same start) and
calls ``policy.predict(obs (N, 6), state, episode_start, deterministic)`` (SB3's
``PolicyPredictor`` protocol) once per control period. Terminated rows are frozen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.rollout import Policy, Trajectory
from pendubot_env._validation import check_positive
from pendubot_env.integrators import DEFAULT_SUBSTEPS
from pendubot_env.task import TERMINATION_REASONS
from pendubot_env.vector import PendubotBatch

__all__ = ["MAX_SUBSTEP", "BatchedRollout", "batched_closed_loop"]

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
        """Row ``i`` as an :class:`agents.rollout.Trajectory` (cut at its termination)."""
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
        Window of :attr:`BatchedRollout.rms_error_tail`, s.
    """
    x0 = np.asarray(x0, dtype=np.float64)
    n = x0.shape[0] if x0.ndim == 2 else -1
    kwargs: dict[str, Any] = {"dt": dt, "episode_duration": duration, "params": params, "exo": exo}
    if substeps is None:
        dt_checked = check_positive(dt, "dt")
        substeps = min(DEFAULT_SUBSTEPS, max(1, math.ceil(dt_checked / MAX_SUBSTEP - 1e-9)))
    kwargs["substeps"] = substeps
    if tau_max is not None:
        kwargs["tau_max"] = tau_max
    if n < 1:
        raise ValueError(f"x0 must have shape (N, 4), got {x0.shape}")
    b = PendubotBatch(n, **kwargs)
    cfg = b.config
    rows = np.arange(n)
    b.seed_rows(rows, [0] * n)  # draws are overridden by x0, w0
    b.reset_rows(
        rows, cfg._check_state_option(x0, (n,)), cfg._check_exo_option(np.asarray(w0), (n,))
    )
    steps = cfg.max_episode_steps
    k_tail = max(1, min(steps, round(tail / cfg.dt)))
    if record:
        states = np.empty((n, steps + 1, 4))
        exos = np.empty((n, steps + 1, 2))
        torques = np.zeros((n, steps))
        rewards = np.zeros((n, steps))
        states[:, 0], exos[:, 0] = b.x.T, b.w.T
    done = np.zeros(n, dtype=np.bool_)
    t_done = np.full(n, np.nan)
    reason = np.full(n, 0, dtype=np.int8)
    err = b.x[1] - b.w[1]
    sq_tail = np.zeros(n)
    policy_state: Any = None
    episode_start = np.ones(n, dtype=np.bool_)
    no_start = np.zeros(n, dtype=np.bool_)
    frozen = np.zeros(0, dtype=np.int64)  # rows that have terminated, frozen from then on
    for k in range(steps):
        # b.obs is a fresh array at every step: no copy needed
        action, policy_state = policy.predict(
            b.obs, state=policy_state, episode_start=episode_start, deterministic=deterministic
        )
        episode_start = no_start
        a = b.check_actions(np.asarray(action).reshape(n, 1))
        if frozen.size:
            xs, ws, ks, obs = b.x[:, frozen], b.w[:, frozen], b.k[frozen], b.obs[frozen]
        b.step(a)
        if frozen.size:  # freeze the rows that had terminated
            b.x[:, frozen], b.w[:, frozen], b.k[frozen], b.obs[frozen] = xs, ws, ks, obs
            b.tau[frozen] = 0.0
            b.reward[frozen] = 0.0
            new = (b.code != 0) & ~done
            live = ~done
            err[live] = b.terms[0, live]
        else:
            new = b.code != 0
            err = b.terms[0].copy()
        if new.any():
            reason[new] = b.code[new]
            t_done[new] = (k + 1) * cfg.dt
            done |= new
            frozen = np.flatnonzero(done)
        if k >= steps - k_tail:
            sq_tail += err * err
        if record:
            states[:, k + 1], exos[:, k + 1] = b.x.T, b.w.T
            torques[:, k], rewards[:, k] = b.tau, b.reward
        if frozen.size == n:  # every row has terminated: the rest would only repeat it
            if record:
                states[:, k + 2 :] = states[:, k + 1 : k + 2]
                exos[:, k + 2 :] = exos[:, k + 1 : k + 2]
                torques[:, k + 1 :] = 0.0
                rewards[:, k + 1 :] = 0.0
            break
    rms = np.where(done, np.nan, np.sqrt(sq_tail / k_tail))
    reasons = np.array(TERMINATION_REASONS, dtype=object)[reason]
    if not record:
        return BatchedRollout(cfg.dt, cfg.tau_max, done, t_done, reasons, err, rms)
    return BatchedRollout(
        cfg.dt, cfg.tau_max, done, t_done, reasons, err, rms,
        np.arange(steps + 1, dtype=np.float64) * cfg.dt, states, exos, torques, rewards,
    )  # fmt: skip
