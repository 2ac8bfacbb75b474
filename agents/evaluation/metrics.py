"""One set of metrics for every policy, computed from a recorded trajectory.

The expert, the baselines and the RL agents are all scored here, after the fact, from the
same arrays (time, state, exosystem state, torque), so a comparison cannot depend on how a
policy was run. Every function accepts a single trajectory (arrays of shape ``(T+1,)`` /
``(T,)``) or a batch (leading dimension ``B``) and reduces over the last (time) axis.

Conventions
-----------
* Tracking error ``e = q2 - w2`` at the samples ``t_k = k dt``; the torque ``tau_k`` is held
  over ``[t_k, t_k+1)``.
* The *steady-state window* is ``t >= window_start`` (default 10 s of a 30 s episode, as in
  the paper's Fig. 2, where the transient is over after a few seconds).
* A trajectory that terminated before the window has no steady state: its window metrics are
  ``inf`` (written as ``null`` in JSON) and it is not a success.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.evaluation.rollout import Trajectory
from pendubot_env.validation import check_positive

__all__ = [
    "METRIC_NAMES",
    "MetricsConfig",
    "compute_metrics",
    "convergence_time",
    "high_frequency_share",
    "summarize",
    "total_variation_per_second",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MetricsConfig:
    """Thresholds and windows of the metrics (all documented in the module docstring).

    Parameters
    ----------
    window_start : float
        Start of the steady-state window, s (>= 0).
    convergence_threshold : float
        ``|e|`` band for the convergence time, rad (> 0). Default 0.05 rad (2.9 deg).
    success_rms : float
        Steady-state RMS error below which a non-terminated episode is a success, rad (> 0).
        Default 0.05 rad: ten times the dt = 0.01 expert's error, far below the 1 rad
        amplitude of the reference.
    chatter_cutoff_hz : float
        Frequency above which torque power counts as chattering, Hz (> 0). Default 5 Hz,
        over 30 times the reference's 0.048 Hz (alpha = 0.3 rad/s) and above the
        closed-loop bandwidth of the expert's sliding dynamics (poles at -5 rad/s).
    saturation_tolerance : float
        ``|tau| >= (1 - tol) tau_max`` counts as "at the torque limit".
    """

    window_start: float = 10.0
    convergence_threshold: float = 0.05
    success_rms: float = 0.05
    chatter_cutoff_hz: float = 5.0
    saturation_tolerance: float = 1e-6

    def __post_init__(self) -> None:
        check_positive(self.window_start, "window_start", strict=False)
        check_positive(self.convergence_threshold, "convergence_threshold")
        check_positive(self.success_rms, "success_rms")
        check_positive(self.chatter_cutoff_hz, "chatter_cutoff_hz")
        check_positive(self.saturation_tolerance, "saturation_tolerance", strict=False)


#: The keys of :func:`compute_metrics`, in table order, with units.
METRIC_NAMES: dict[str, str] = {
    "rms_error": "rad",
    "max_error": "rad",
    "iae": "rad s",
    "convergence_time": "s",
    "control_effort": "N^2 m^2 s",
    "peak_torque": "N m",
    "saturation_fraction": "-",
    "torque_tv_per_s": "N m / s",
    "hf_power_share": "-",
    "terminated": "-",
    "success": "-",
}


def convergence_time(time: ArrayLike, error: ArrayLike, threshold: float) -> FloatArray:
    """First time after which ``|error|`` stays below ``threshold`` until the end, s.

    ``inf`` if the error is above the threshold at the last sample. Works on the last axis.
    """
    t = np.asarray(time, dtype=np.float64)
    e = np.abs(np.asarray(error, dtype=np.float64))
    n = e.shape[-1]
    above = e >= threshold
    last_above = n - 1 - np.argmax(above[..., ::-1], axis=-1)  # meaningful where any above
    first_inside = np.where(above.any(axis=-1), last_above + 1, 0)
    tt = np.broadcast_to(t, e.shape)
    idx = np.minimum(first_inside, n - 1)[..., None]
    conv = np.take_along_axis(tt, idx, axis=-1)[..., 0]
    return np.where(above[..., -1], np.inf, conv)


def total_variation_per_second(torque: ArrayLike, dt: float) -> FloatArray:
    """``sum |tau_k+1 - tau_k| / (n dt)``: torque total variation per second, N m / s."""
    tau = np.asarray(torque, dtype=np.float64)
    n = tau.shape[-1]
    if n < 2:
        return np.zeros(tau.shape[:-1])
    return np.sum(np.abs(np.diff(tau, axis=-1)), axis=-1) / (n * dt)


def high_frequency_share(torque: ArrayLike, dt: float, cutoff_hz: float) -> FloatArray:
    """Share of the torque's power (mean removed) above ``cutoff_hz``, in [0, 1].

    One-sided periodogram of the torque samples; 0 for a constant torque.
    """
    tau = np.asarray(torque, dtype=np.float64)
    if tau.shape[-1] < 4:
        return np.zeros(tau.shape[:-1])
    x = tau - tau.mean(axis=-1, keepdims=True)
    spec = np.abs(np.fft.rfft(x, axis=-1)) ** 2
    freqs = np.fft.rfftfreq(tau.shape[-1], d=dt)
    total = spec.sum(axis=-1)
    high = spec[..., freqs > cutoff_hz].sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(total > 0, high / np.where(total > 0, total, 1.0), 0.0)
    return share


def compute_metrics(traj: Trajectory, config: MetricsConfig | None = None) -> dict[str, Any]:
    """Score one recorded episode.

    Returns
    -------
    dict
        ``rms_error``, ``max_error``, ``iae`` (integral of ``|e|``) over the steady-state
        window (rad, rad, rad s); ``convergence_time`` (s, see :func:`convergence_time`);
        ``control_effort`` (integral of ``tau^2``, N^2 m^2 s) and ``peak_torque`` (N m) over
        the whole episode; ``saturation_fraction`` (share of steps at the torque limit);
        ``torque_tv_per_s`` and ``hf_power_share`` (chattering, over the window);
        ``terminated`` and ``success`` (bool).
    """
    cfg = config or MetricsConfig()
    dt = traj.dt
    e = traj.tracking_error
    t = traj.time
    tau = traj.torque
    in_win = t >= cfg.window_start - 1e-9 * dt
    # torque samples whose hold interval starts in the window
    tau_win = tau[in_win[:-1]]
    has_window = bool(in_win.sum() >= 2) and not traj.terminated
    if has_window:
        ew = e[in_win]
        rms = float(np.sqrt(np.mean(ew**2)))
        mx = float(np.max(np.abs(ew)))
        iae = float(np.sum(np.abs(ew[:-1])) * dt)
        tv = float(total_variation_per_second(tau_win, dt))
        hf = float(high_frequency_share(tau_win, dt, cfg.chatter_cutoff_hz))
    else:
        rms = mx = iae = tv = hf = math.inf
    conv = math.inf if traj.terminated else float(convergence_time(t, e, cfg.convergence_threshold))
    at_limit = np.abs(tau) >= (1.0 - cfg.saturation_tolerance) * traj.tau_max
    return {
        "rms_error": rms,
        "max_error": mx,
        "iae": iae,
        "convergence_time": conv,
        "control_effort": float(np.sum(tau**2) * dt),
        "peak_torque": float(np.max(np.abs(tau))) if tau.size else 0.0,
        "saturation_fraction": float(np.mean(at_limit)) if tau.size else 0.0,
        "torque_tv_per_s": tv,
        "hf_power_share": hf,
        "terminated": bool(traj.terminated),
        "success": bool(has_window and rms < cfg.success_rms),
    }


def summarize(per_episode: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate per-episode metrics: mean and median of each (finite entries only),
    the success rate and the number of episodes."""
    if not per_episode:
        raise ValueError("per_episode must contain at least one episode")
    out: dict[str, Any] = {"episodes": len(per_episode)}
    for key in METRIC_NAMES:
        vals = np.array([float(m[key]) for m in per_episode])
        if key in ("terminated", "success"):
            out[f"{key}_rate"] = float(vals.mean())
            continue
        finite = vals[np.isfinite(vals)]
        out[f"{key}_mean"] = float(finite.mean()) if finite.size else math.inf
        out[f"{key}_median"] = float(np.median(finite)) if finite.size else math.inf
        out[f"{key}_finite"] = int(finite.size)
    return out


def config_dict(config: MetricsConfig) -> dict[str, float]:
    """The configuration as a plain dict (for recording next to results)."""
    return asdict(config)
