"""Score any policy on a set of initial conditions, through one path: the batched closed loop
(:func:`agents.evaluation.batch_rollout.rollout_batches`, row for row the env's own dynamics)
and the metrics of :mod:`agents.evaluation.metrics`.

* :func:`run_suite` runs a :class:`agents.evaluation.suite.Suite` (``pendubot compare``),
* :func:`evaluate_episodes` runs seeded env resets (``pendubot evaluate``),

and both return :class:`EpisodeResult` rows that :func:`summarize_results` aggregates. The
expert, the baselines and SB3 agents go through exactly the same code.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents import outputs
from agents.evaluation.batch_rollout import (
    Progress,
    RowSplitPolicy,
    policy_on_rows,
    rollout_batches,
    start_batch,
)
from agents.evaluation.metrics import (
    MetricsConfig,
    compute_metrics,
    summarize,
)
from agents.evaluation.rollout import Trajectory
from agents.evaluation.suite import Condition, Suite
from agents.policies.base import Policy
from agents.policies.registry import (
    check_distinct,
    make_policy,
)
from pendubot_env.batch import PendubotBatch
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import check_int, check_positive

__all__ = [
    "BYTES_PER_SAMPLE",
    "MAX_SAMPLES",
    "EpisodeResult",
    "check_size",
    "evaluate_episodes",
    "format_table",
    "run_conditions",
    "run_policies",
    "run_suite",
    "summarize_results",
]

#: Most episodes x control periods one run may simulate (about 2.5 GB of trajectories).
MAX_SAMPLES = 20_000_000


#: Memory of one recorded control period of one episode (state, reference, torque,
#: reward in float64, and the metrics' copies), bytes.
BYTES_PER_SAMPLE = 128


def check_size(episodes: int, duration: float, dt: float) -> int:
    """Check that ``episodes`` episodes of ``duration`` s at ``dt`` fit the limit.

    Parameters
    ----------
    episodes : int
    duration, dt : float
        Episode length and control period, s (> 0; ``dt <= duration``).

    Returns
    -------
    int
        Control periods per episode.

    Raises
    ------
    ValueError
        ``dt > duration`` (an episode without a single control period), or more than
        :data:`MAX_SAMPLES` episode-steps, with the estimated memory.
    """
    if dt > duration:
        raise ValueError(f"dt = {dt:g} s is longer than the episode ({duration:g} s)")
    steps = max(1, round(duration / dt))
    total = episodes * steps
    if total > MAX_SAMPLES:
        gb = total * BYTES_PER_SAMPLE / 1e9
        raise ValueError(
            f"{episodes} episode(s) of {steps} control periods ({duration:g} s at dt = {dt:g} s) "
            f"are {total:.3g} steps, about {gb:.3g} GB of trajectories; the limit is "
            f"{MAX_SAMPLES:.3g} steps (fewer episodes or a larger dt)"
        )
    return steps


@dataclass(frozen=True)
class EpisodeResult:
    """One scored episode.

    Attributes
    ----------
    policy : str
        The policy name (as given to :func:`agents.policies.registry.make_policy`).
    condition : Condition
    metrics : dict
        :func:`agents.evaluation.metrics.compute_metrics` of the episode.
    trajectory : Trajectory or None
        Kept only when asked for (``keep_trajectories``).
    """

    policy: str
    condition: Condition
    metrics: dict[str, Any]
    trajectory: Trajectory | None = None

    def row(self) -> dict[str, Any]:
        """A flat dict for CSV/JSON: policy, condition fields and metrics."""
        c = self.condition
        return {
            "policy": self.policy,
            "condition": c.name,
            "category": c.category,
            "group": c.group,
            "alpha": c.alpha,
            "amplitude": math.hypot(*c.w0),
            **self.metrics,
        }


def run_conditions(
    policy: str,
    conditions: Sequence[Condition],
    *,
    duration: float,
    dt: float = 0.01,
    nominal: PendubotParams | None = None,
    config: MetricsConfig | None = None,
    keep_trajectories: bool = False,
    progress: Any = None,
) -> list[EpisodeResult]:
    """Run ``policy`` on ``conditions`` (batched per plant and frequency) and score each.

    Parameters
    ----------
    policy : str
        A name accepted by :func:`agents.policies.registry.make_policy`.
    conditions : sequence of Condition
    duration : float
        Episode length, s.
    dt : float
        Control period, s.
    nominal : PendubotParams, optional
        The controllers' nominal model (default: the paper's), whatever each plant is.
    config : MetricsConfig, optional
    keep_trajectories : bool
        Keep each episode's :class:`~agents.evaluation.rollout.Trajectory` in the result.
    progress : tqdm-like, optional
        ``progress.update(n)`` is called as episodes are done (``n`` of them in all).

    Returns
    -------
    list of EpisodeResult
        In the order of ``conditions``.
    """
    return run_policies(
        [policy],
        conditions,
        duration=duration,
        dt=dt,
        nominal=nominal,
        config=config,
        keep_trajectories=keep_trajectories,
        progress=progress,
    )[0][0]


def run_policies(
    policies: Sequence[str],
    conditions: Sequence[Condition],
    *,
    duration: float,
    dt: float = 0.01,
    nominal: PendubotParams | None = None,
    config: MetricsConfig | None = None,
    keep_trajectories: bool = False,
    progress: Any = None,
) -> list[tuple[list[EpisodeResult], float]]:
    """:func:`run_conditions` of several (distinct) policies, in one closed loop per torque
    limit for as many of them as :data:`MAX_SAMPLES` allows.

    Each batch of plant and frequency holds the episodes of every policy, one block per
    policy, and each policy is asked once per control period about its own rows, in the order
    of its own run: the rows of a closed loop are independent, so every result is that of
    :func:`run_conditions` to the bit, at the cost of one loop for all.

    Returns
    -------
    list of (list of EpisodeResult, float)
        Per policy, its results (in the order of ``conditions``) and its seconds: the wall
        time of its run if it ran alone; otherwise the time of its own ``predict`` calls and
        scoring, plus an equal share of the rest of the shared run (the simulation). The
        arguments and ``progress`` (``n`` episodes per policy) are as for
        :func:`run_conditions`.
    """
    if isinstance(policies, str) or len(policies) != 1:
        policies = check_distinct(policies)  # their rows would share one loop
    duration = check_positive(duration, "duration")
    dt = check_positive(dt, "dt")
    steps = check_size(len(conditions), duration, dt)
    cfg = config or MetricsConfig()
    per_run = max(1, MAX_SAMPLES // max(1, len(conditions) * steps))
    out: list[tuple[list[EpisodeResult], float]] = []
    for at in range(0, len(policies), per_run):
        out += _run_together(
            policies[at : at + per_run],
            conditions,
            duration=duration,
            dt=dt,
            nominal=nominal,
            config=cfg,
            keep_trajectories=keep_trajectories,
            progress=progress,
        )
    return out


def _run_together(
    policies: Sequence[str],
    conditions: Sequence[Condition],
    *,
    duration: float,
    dt: float,
    nominal: PendubotParams | None,
    config: MetricsConfig,
    keep_trajectories: bool,
    progress: Any,
) -> list[tuple[list[EpisodeResult], float]]:
    """:func:`run_policies` of policies that fit one closed loop per torque limit."""
    t0 = time.perf_counter()
    k, n = len(policies), len(conditions)
    loops = [_closed_loops(p, conditions, dt, nominal) for p in policies]
    timed = [[_Timed(pol) for pol, _ in lp] for lp in loops]
    results: list[list[EpisodeResult | None]] = [[None] * n for _ in policies]
    scoring = [0.0] * k
    for j, (pol, members) in enumerate(loops[0]):  # the same members for every policy
        batches, rows = _blocks(members, conditions, k, duration, dt)
        policy = pol if k == 1 else RowSplitPolicy([t[j] for t in timed], rows, sum(map(len, rows)))
        order = [i for _, _, idx, _ in members for i in idx]
        steps = batches[0].config.max_episode_steps
        bar = None if progress is None else Progress(progress, k * len(order), steps)
        out = rollout_batches(policy, batches, progress=bar)
        for p, (name, mine) in enumerate(zip(policies, rows, strict=True)):
            t = time.perf_counter()
            for r, i in zip(mine.tolist(), order, strict=True):
                traj = out.trajectory(r)
                results[p][i] = EpisodeResult(
                    name,
                    conditions[i],
                    compute_metrics(traj, config),
                    traj if keep_trajectories else None,
                )
            scoring[p] += time.perf_counter() - t
    total = time.perf_counter() - t0
    own = [sum(t.seconds for t in ts) + s for ts, s in zip(timed, scoring, strict=True)]
    shared = (total - sum(own)) / k
    seconds = [total] if k == 1 else [o + shared for o in own]
    return [
        ([r for r in res if r is not None], sec) for res, sec in zip(results, seconds, strict=True)
    ]


def _blocks(
    members: Sequence[_Member],
    conditions: Sequence[Condition],
    k: int,
    duration: float,
    dt: float,
) -> tuple[list[PendubotBatch], list[NDArray[np.int64]]]:
    """One batch per member (plant and frequency) holding its episodes ``k`` times, one block
    per policy; and each policy's rows of the loop, member after member (the order of its
    own run)."""
    batches: list[PendubotBatch] = []
    rows: list[list[NDArray[np.int64]]] = [[] for _ in range(k)]
    start = 0
    for plant, exo, idx, _ in members:
        m = len(idx)
        batches.append(
            start_batch(
                [conditions[i].x0 for i in idx] * k,
                [conditions[i].w0 for i in idx] * k,
                duration=duration,
                dt=dt,
                params=plant,
                exo=exo,
                tau_max=plant.tau_max,
            )
        )
        for p in range(k):
            rows[p].append(np.arange(start + p * m, start + (p + 1) * m))
        start += k * m
    return batches, [np.concatenate(r) for r in rows]


class _Timed:
    """A policy whose ``predict`` calls are timed (:attr:`seconds`, wall clock)."""

    def __init__(self, policy: Policy) -> None:
        self.policy, self.seconds = policy, 0.0

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        t0 = time.perf_counter()
        try:
            return self.policy.predict(
                observation, state=state, episode_start=episode_start, deterministic=deterministic
            )
        finally:
            self.seconds += time.perf_counter() - t0


_Member = tuple[PendubotParams, ExosystemParams, list[int], Policy]


def _closed_loops(
    policy: str, conditions: Sequence[Condition], dt: float, nominal: PendubotParams | None
) -> list[tuple[Policy, list[_Member]]]:
    """The closed loops that run ``conditions``: one per torque limit.

    The conditions are grouped by plant and reference frequency (a batch of the env per
    group). The policy depends only on the frequency and the torque limit (a regulator is
    designed for them; an SB3 agent, which sees only the observation, is one object for all:
    what :func:`~agents.policies.registry.make_policy` returns for a loaded model), so it is
    built once per frequency and torque limit and shared by the groups that differ only by
    their plant: its recurrent state is per row. The groups of one torque limit run in one
    closed loop, each a batch of its own, behind a
    :class:`~agents.evaluation.batch_rollout.RowSplitPolicy`: each distinct policy is asked
    once per control period for all its rows, and the loop's own cost is paid once.
    """
    groups: dict[tuple[PendubotParams, float], list[int]] = {}
    for i, c in enumerate(conditions):
        if not isinstance(c, Condition):
            raise TypeError(f"conditions[{i}] must be a Condition, got {type(c).__name__}")
        groups.setdefault((c.plant, c.alpha), []).append(i)
    loops: dict[float, list[_Member]] = {}
    built: dict[tuple[float, float], Policy] = {}
    for (plant, alpha), idx in groups.items():
        key = (alpha, plant.tau_max)
        if key not in built:
            built[key] = make_policy(
                policy, params=nominal, alpha=alpha, dt=dt, tau_max=plant.tau_max
            )
        pol = built[key]
        amp = float(np.hypot(*conditions[idx[0]].w0))
        exo = ExosystemParams(alpha=alpha, amplitude=amp)
        loops.setdefault(plant.tau_max, []).append((plant, exo, idx, pol))
    return [(_row_split(members), members) for members in loops.values()]


def _row_split(members: Sequence[_Member]) -> Policy:
    """The members' policies on their rows (in member order) behind one ``predict``
    (:func:`~agents.evaluation.batch_rollout.policy_on_rows`)."""
    parts, start = [], 0
    for _, _, idx, pol in members:
        parts.append((pol, np.arange(start, start + len(idx), dtype=np.int64)))
        start += len(idx)
    return policy_on_rows(parts, start)


def run_suite(
    policy: str,
    suite: Suite,
    *,
    nominal: PendubotParams | None = None,
    config: MetricsConfig | None = None,
    keep_trajectories: bool = False,
    progress: Any = None,
) -> list[EpisodeResult]:
    """:func:`run_conditions` over a :class:`~agents.evaluation.suite.Suite`'s conditions and
    settings."""
    return run_conditions(
        policy,
        suite.conditions,
        duration=suite.duration,
        dt=suite.dt,
        nominal=nominal,
        config=config,
        keep_trajectories=keep_trajectories,
        progress=progress,
    )


def evaluate_episodes(
    policy: str,
    *,
    episodes: int = 10,
    seed: int = 0,
    dt: float = 0.01,
    plant: PendubotParams | None = None,
    exo: ExosystemParams | None = None,
    duration: float = 30.0,
    config: MetricsConfig | None = None,
    keep_trajectories: bool = False,
) -> list[EpisodeResult]:
    """Episodes of ``PendubotTrack-v0`` started by its own seeded resets.

    Episode ``i`` starts where ``PendubotTrackEnv(dt=dt, params=plant, exo=exo)`` resets with
    ``seed + i`` (Gymnasium's convention for vectorised seeding) and runs ``duration`` seconds
    (the env's 30 s by default) in the batched closed loop, which follows the env step for step.
    """
    episodes = check_int(episodes, "episodes", minimum=1)
    seed = check_int(seed, "seed", minimum=0)
    check_size(episodes, check_positive(duration, "duration"), check_positive(dt, "dt"))
    plant = PendubotParams() if plant is None else plant
    exo = ExosystemParams() if exo is None else exo
    env = PendubotTrackEnv(params=plant, exo=exo, dt=dt)
    conds = []
    for i in range(episodes):
        _, info = env.reset(seed=seed + i)
        x, w = info["state"], info["exo_state"]
        conds.append(
            Condition(
                f"seed{seed + i}",
                "nominal",
                "env",
                (float(x[0]), float(x[1]), float(x[2]), float(x[3])),
                (float(w[0]), float(w[1])),
                exo.alpha,
                plant,
            )
        )
    env.close()
    return run_conditions(
        policy,
        conds,
        duration=duration,
        dt=dt,
        config=config,
        keep_trajectories=keep_trajectories,
    )


def summarize_results(results: Iterable[EpisodeResult]) -> dict[str, dict[str, Any]]:
    """:func:`agents.evaluation.metrics.summarize` per category and over ``"all"`` episodes."""
    by_cat: dict[str, list[dict[str, Any]]] = {}
    rows = list(results)
    if not rows:
        raise ValueError("results must contain at least one episode")
    for r in rows:
        by_cat.setdefault(r.condition.category, []).append(r.metrics)
    out = {cat: summarize(ms) for cat, ms in by_cat.items()}
    out["all"] = summarize([r.metrics for r in rows])
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf"
        if math.isnan(v):
            return "nan"
        if v != 0 and (abs(v) < 1e-2 or abs(v) >= 1e4):
            return f"{v:.3e}"
        return f"{v:.4g}"
    return str(v)


def format_table(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    """A GitHub-markdown table of ``rows`` (dicts) restricted to ``columns``."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as strict JSON (non-finite floats as ``null``) atomically, creating
    parent directories (:func:`agents.outputs.write_json`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    outputs.write_json(path, data)
