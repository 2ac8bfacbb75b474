"""The super-twisting expert at the RL edge: construction from an env, rollouts and metrics.

* :func:`~agents.policies.classical.make_expert` builds a
  :class:`controllers.policy.SuperTwistingExpert` whose control period and torque limit are
  read from the environment (they must match).
* :func:`rollout_env` runs one episode of ``PendubotTrack-v0`` through the expert's
  ``predict`` and records the float64 trajectory from ``info``.
* :func:`simulate_closed_loop` runs the same loop without the env, batched over initial
  conditions, on the float64 state (:func:`agents.evaluation.batch_rollout.run_closed_loop`).
* :func:`tracking_metrics` computes the metrics of ``pendubot reproduce``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.evaluation.batch_rollout import Segment, run_closed_loop, start_batch
from agents.evaluation.metrics import convergence_time, total_variation_per_second
from agents.evaluation.rollout import rollout
from controllers.policy import SuperTwistingExpert
from pendubot_env.integrators import DEFAULT_SUBSTEPS
from pendubot_env.params import PendubotParams
from pendubot_env.validation import as_state, check_int, check_positive

__all__ = [
    "PAPER_EXO_STATE",
    "PAPER_STATE",
    "rollout_env",
    "simulate_closed_loop",
    "tracking_metrics",
]

FloatArray = NDArray[np.float64]


#: The paper's initial plant state (Section V).
PAPER_STATE = (1.3, 0.2, 0.0, 0.0)


#: The paper's initial exosystem state: the reference starts at its peak, amplitude 1 rad.
PAPER_EXO_STATE = (0.0, 1.0)


def rollout_env(
    env: gym.Env[Any, Any],
    expert: SuperTwistingExpert,
    *,
    state: ArrayLike = PAPER_STATE,
    exo_state: ArrayLike = PAPER_EXO_STATE,
    seed: int | None = None,
) -> dict[str, FloatArray | str]:
    """One episode through ``expert.predict``, from ``state`` and ``exo_state``.

    Returns
    -------
    dict
        ``t`` (K,), s; ``x`` (K, 4) and ``w`` (K, 2) at the samples (float64, from ``info``);
        ``tau`` (K,), N m, the torque applied over ``[t_k, t_k + dt]``; ``sigma`` (K,), the
        sliding variable at the samples (eq. (36), on the float64 state);
        ``termination_reason`` ("" if the episode was truncated at its time limit).
    """
    traj = rollout(env, expert, seed=seed, options={"state": state, "exo_state": exo_state})
    # the samples at which the expert acted: every recorded state but the last
    x = traj.state[:-1]
    w = traj.exo_state[:-1]
    return {
        "t": traj.time[:-1],
        "x": x,
        "w": w,
        "tau": traj.torque,
        "sigma": expert.surface.sigma(x, w),
        "termination_reason": traj.termination_reason,
    }


def simulate_closed_loop(
    expert: SuperTwistingExpert,
    x0: ArrayLike,
    w0: ArrayLike,
    duration: float,
    *,
    plant: PendubotParams | None = None,
    alpha: float | None = None,
    substeps: int = DEFAULT_SUBSTEPS,
) -> dict[str, FloatArray]:
    """The closed loop of ``PendubotTrack-v0`` without the env, batched over initial states.

    Same sampling as the env: the expert acts on the float64 state at ``t_k = k dt`` (the env
    hands it float32), the torque is held over the period and integrated by classical RK4
    with ``substeps`` steps, and the exosystem is propagated exactly.

    Parameters
    ----------
    expert : SuperTwistingExpert
    x0 : array_like, shape (4,) or (N, 4)
    w0 : array_like, shape (2,) or (N, 2)
    duration : float
        Simulated time, s; ``round(duration / expert.dt)`` samples.
    plant : PendubotParams, optional
        The plant's parameters (default: the paper's), independent of the expert's.
    alpha : float, optional
        Exosystem frequency of the plant's reference (default: ``expert.alpha``).
    substeps : int

    Returns
    -------
    dict of ndarray
        ``t`` (K,), ``x`` (K, N, 4), ``w`` (K, N, 2), ``tau`` (K, N), ``sigma`` (K, N); for
        unbatched ``x0`` the ``N`` axis is dropped. Rows that leave ``|q2| < pi/2`` keep being
        integrated (check ``x`` for the admissible region).
    """
    x0 = as_state(x0, "x0")
    w0 = as_state(w0, "w0", size=2)
    unbatched = x0.ndim == 1 and w0.ndim == 1
    if x0.ndim > 2 or w0.ndim > 2:
        raise ValueError(
            f"x0 and w0 must be (4,)/(N, 4) and (2,)/(N, 2), got {x0.shape}, {w0.shape}"
        )
    x2, w2 = np.atleast_2d(x0), np.atleast_2d(w0)
    n = max(x2.shape[0], w2.shape[0])
    try:
        xb = np.array(np.broadcast_to(x2, (n, 4)), dtype=np.float64)
        wb = np.array(np.broadcast_to(w2, (n, 2)), dtype=np.float64)
    except ValueError:
        raise ValueError(f"x0 and w0 batch sizes differ: {x0.shape}, {w0.shape}") from None
    duration = check_positive(duration, "duration")
    substeps = check_int(substeps, "substeps")
    plant = PendubotParams() if plant is None else plant
    a = expert.alpha if alpha is None else check_positive(alpha, "alpha")
    k_steps = max(1, round(duration / expert.dt))
    # the task without its bounds: a start anywhere in the admissible region is kept
    # integrating (the loop runs unfrozen), as the controller studies need
    b = start_batch(
        xb,
        wb,
        duration=duration,
        dt=expert.dt,
        params=plant.replace(tau_max=expert.tau_max),
        exo={"alpha": a},
        substeps=substeps,
    )
    res = run_closed_loop(expert, [Segment(b)], k_steps, use_control=True, freeze=False)
    assert res.state is not None and res.exo_state is not None and res.torque is not None
    t: FloatArray = np.arange(k_steps, dtype=np.float64) * float(expert.dt)
    out: dict[str, FloatArray] = {
        "t": t,
        "x": res.state[:, :k_steps].transpose(1, 0, 2),
        "w": res.exo_state[:, :k_steps].transpose(1, 0, 2),
        "tau": res.torque.T,
        "sigma": res.sigma.T if res.sigma is not None else np.zeros((k_steps, n)),
    }
    if unbatched:
        out = {k: (v if k == "t" else v[:, 0]) for k, v in out.items()}
    return out


def tracking_metrics(
    t: ArrayLike,
    x: ArrayLike,
    w: ArrayLike,
    tau: ArrayLike,
    sigma: ArrayLike,
    *,
    window: tuple[float, float] = (10.0, 30.0),
    band: float = 1e-2,
) -> dict[str, float]:
    """Metrics of ``pendubot reproduce`` for one trajectory (the arrays of :func:`rollout_env`).

    Returns
    -------
    dict
        ``rms_error``, ``max_error``: of ``q2 - w2`` over ``t`` in ``window`` (rad);
        ``reaching_time``: the first time after which ``|sigma| < band`` at every later
        sample (s; ``inf`` if the last sample is outside the band);
        ``max_torque`` (N m) over the whole run; ``q1_min_deg``, ``q1_max_deg``;
        ``torque_tv_per_s``: :func:`agents.evaluation.metrics.total_variation_per_second` of the
        torque samples in ``window`` (N m / s), the definition every policy is scored with.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    sigma = np.asarray(sigma, dtype=np.float64)
    band = check_positive(band, "band")
    lo, hi = window
    m = (t >= lo) & (t <= hi)
    if not np.any(m):
        raise ValueError(f"no samples in the window {window}; the run ends at t = {t[-1]:.3g} s")
    e = x[..., 1] - w[..., 1]
    reaching = float(convergence_time(t, sigma, band))
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    return {
        "rms_error": float(np.sqrt(np.mean(e[m] ** 2))),
        "max_error": float(np.max(np.abs(e[m]))),
        "reaching_time": reaching,
        "max_torque": float(np.max(np.abs(tau))),
        "q1_min_deg": float(np.degrees(np.min(x[..., 0]))),
        "q1_max_deg": float(np.degrees(np.max(x[..., 0]))),
        "torque_tv_per_s": float(total_variation_per_second(tau[m], dt)),
    }
