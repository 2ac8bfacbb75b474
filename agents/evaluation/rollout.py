"""Recording closed-loop episodes of any policy that follows SB3's ``predict`` protocol.

A policy is anything with ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)``: an SB3 model, the super-twisting expert, a baseline
controller. :func:`rollout` runs one episode on a single environment and returns a
:class:`Trajectory`, from which :mod:`agents.evaluation.metrics` scores it after the fact.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from agents.outputs import atomic_path
from agents.policies.base import Policy

__all__ = ["Trajectory", "rollout"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """One recorded episode, in physical units (float64).

    Attributes
    ----------
    dt : float
        Control period, s.
    tau_max : float
        Torque limit of the plant, N m.
    time : ndarray, shape (T + 1,)
        Sample times ``k dt``, s.
    state : ndarray, shape (T + 1, 4)
        ``(q1, q2, dq1, dq2)`` at each sample.
    exo_state : ndarray, shape (T + 1, 2)
        ``(w1, w2)`` at each sample; the reference is ``w2``.
    torque : ndarray, shape (T,)
        Torque applied over ``[t_k, t_k+1)``, N m.
    reward : ndarray, shape (T,)
        Reward of each step.
    terminated, truncated : bool
        How the episode ended (both False when stopped by ``max_steps``).
    termination_reason : str
        The env's ``info["termination_reason"]`` at the end ("" if not terminated).
    extras : dict of str to ndarray
        Optional per-step series a controller exposes (e.g. ``sigma``), shape (T,) each.
    """

    dt: float
    tau_max: float
    time: FloatArray
    state: FloatArray
    exo_state: FloatArray
    torque: FloatArray
    reward: FloatArray
    terminated: bool = False
    truncated: bool = False
    termination_reason: str = ""
    extras: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def reference(self) -> FloatArray:
        """The reference ``r = w2`` at each sample, rad."""
        return self.exo_state[:, 1]

    @property
    def tracking_error(self) -> FloatArray:
        """``q2 - w2`` at each sample, rad."""
        return self.state[:, 1] - self.exo_state[:, 1]

    @property
    def duration(self) -> float:
        """Simulated time covered, s."""
        return float(self.time[-1])

    def save(self, path: str | Path) -> None:
        """Write to a ``.npz`` file (arrays) with the scalar fields as JSON metadata."""
        meta = {
            "dt": self.dt,
            "tau_max": self.tau_max,
            "terminated": self.terminated,
            "truncated": self.truncated,
            "termination_reason": self.termination_reason,
        }
        arrays: dict[str, Any] = {
            "meta": np.array(json.dumps(meta)),
            "time": self.time,
            "state": self.state,
            "exo_state": self.exo_state,
            "torque": self.torque,
            "reward": self.reward,
        }
        arrays.update({f"extra_{k}": v for k, v in self.extras.items()})
        target = Path(path)
        if target.suffix != ".npz":  # as numpy names it
            target = target.with_name(target.name + ".npz")
        with atomic_path(target) as tmp:
            np.savez_compressed(tmp, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            extras = {k[6:]: data[k] for k in data.files if k.startswith("extra_")}
            return cls(
                time=data["time"],
                state=data["state"],
                exo_state=data["exo_state"],
                torque=data["torque"],
                reward=data["reward"],
                extras=extras,
                **meta,
            )


def rollout(
    env: gym.Env[Any, Any],
    policy: Policy,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    deterministic: bool = True,
    max_steps: int | None = None,
    extras: tuple[str, ...] = (),
) -> Trajectory:
    """Run one episode of ``policy`` on ``env`` and record it.

    Parameters
    ----------
    env : gymnasium.Env
        A ``PendubotTrack`` environment (possibly wrapped); its ``info`` supplies the
        float64 state, exosystem state and torque.
    policy : Policy
        Called as ``policy.predict(obs[None], state, episode_start, deterministic)``
        with a batch of one, so recurrent state (the super-twisting integral) is threaded
        and reset at the episode start exactly as SB3's ``evaluate_policy`` does.
    seed, options : passed to ``env.reset``.
    deterministic : bool
        Passed to ``predict``.
    max_steps : int, optional
        Stop after this many steps (default: run until terminated or truncated).
    extras : tuple of str
        Names of per-step diagnostics to record from the policy's
        ``last_diagnostics`` dict, if it has one (e.g. ``("sigma",)`` for the expert).

    Returns
    -------
    Trajectory
    """
    if max_steps is not None and (not isinstance(max_steps, int) or max_steps < 1):
        raise ValueError(f"max_steps must be a positive integer or None, got {max_steps!r}")
    obs, info = env.reset(seed=seed, options=options)
    unwrapped = env.unwrapped
    states = [np.asarray(info["state"], dtype=np.float64)]
    exo = [np.asarray(info["exo_state"], dtype=np.float64)]
    times = [float(info["time"])]
    torques: list[float] = []
    rewards: list[float] = []
    extra_series: dict[str, list[float]] = {k: [] for k in extras}
    state: Any = None
    episode_start = np.ones((1,), dtype=bool)
    terminated = truncated = False
    reason = ""
    steps = 0
    while True:
        action, state = policy.predict(
            obs[None], state=state, episode_start=episode_start, deterministic=deterministic
        )
        episode_start = np.zeros((1,), dtype=bool)
        diag = getattr(policy, "last_diagnostics", None) or {}
        for k in extras:
            extra_series[k].append(float(np.asarray(diag[k]).reshape(-1)[0]))
        obs, reward, terminated, truncated, info = env.step(np.asarray(action).reshape(-1))
        states.append(np.asarray(info["state"], dtype=np.float64))
        exo.append(np.asarray(info["exo_state"], dtype=np.float64))
        times.append(float(info["time"]))
        torques.append(float(info["torque"]))
        rewards.append(float(reward))
        steps += 1
        if terminated or truncated or (max_steps is not None and steps >= max_steps):
            reason = str(info.get("termination_reason", ""))
            break
    return Trajectory(
        dt=float(unwrapped.dt),  # type: ignore[attr-defined]
        tau_max=float(unwrapped.tau_max),  # type: ignore[attr-defined]
        time=np.array(times),
        state=np.array(states),
        exo_state=np.array(exo),
        torque=np.array(torques),
        reward=np.array(rewards),
        terminated=bool(terminated),
        truncated=bool(truncated),
        termination_reason=reason,
        extras={k: np.array(v) for k, v in extra_series.items()},
    )
