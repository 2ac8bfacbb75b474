"""The held-out evaluation of ``pendubot train``: its starts, its score and its callbacks.

Evaluation runs on a held-out set of seeded starting states (:data:`EVAL_SEED`, the env's
default 30 s episodes at the training ``dt``; a residual run and one with
``domain_randomization`` also on held-out plants, :func:`eval_plants`) with
:func:`agents.evaluation.batch_rollout.batched_closed_loop` and scores with
:mod:`agents.evaluation.metrics`, like every other policy of the package
(:func:`evaluate_starts`). :class:`TrackingEvalCallback` runs it every ``eval_freq``
env-steps and keeps the best model (:func:`checkpoint_score`); :class:`TqdmCallback` is the
progress bar; :class:`InterruptCallback` raises a Ctrl-C at a step's end.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from agents.evaluation.batch_rollout import rollout_batches, start_batch
from agents.evaluation.metrics import MetricsConfig, compute_metrics, summarize
from agents.outputs import SafePointInterrupt, write_json
from agents.policies.residual import TRAIN_RANDOMIZATION
from agents.rl.imitation import RawObsPolicy
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import PendubotParams
from pendubot_env.validation import check_int
from pendubot_env.wrappers import DomainRandomization

__all__ = [
    "EVAL_SEED",
    "InterruptCallback",
    "TqdmCallback",
    "TrackingEvalCallback",
    "checkpoint_score",
    "eval_plants",
    "eval_starts",
    "evaluate_starts",
    "residual_eval_plants",
]

#: Seeds ``EVAL_SEED + i`` draw the held-out evaluation starts (disjoint from training seeds
#: as long as those stay below it).
EVAL_SEED = 1_000_000


def residual_eval_plants(n: int, params: PendubotParams) -> list[PendubotParams]:
    """The held-out plants of a residual run: :func:`eval_plants` with the training ranges
    (:data:`agents.policies.residual.TRAIN_RANDOMIZATION`)."""
    return eval_plants(
        n,
        params,
        scale_ranges=TRAIN_RANDOMIZATION["scale_ranges"],
        value_ranges=TRAIN_RANDOMIZATION["value_ranges"],
    )


def eval_plants(
    n: int,
    params: PendubotParams,
    *,
    scale_ranges: Mapping[str, tuple[float, float]] | None = None,
    value_ranges: Mapping[str, tuple[float, float]] | None = None,
    tied: Mapping[str, str] | None = None,
) -> list[PendubotParams]:
    """The held-out plants of a run on randomised plants: ``params`` and ``n`` plants drawn
    by :class:`pendubot_env.wrappers.DomainRandomization` with the training ranges from seed
    :data:`EVAL_SEED` (the same for every run with these ranges)."""
    check_int(n, "eval_plants", minimum=0)
    dr = DomainRandomization(
        PendubotTrackEnv(params=params),
        scale_ranges=scale_ranges,
        value_ranges=value_ranges,
        tied=tied,
    )
    plants = [params]
    for i in range(n):
        _, info = dr.reset(seed=EVAL_SEED if i == 0 else None)
        plants.append(info["plant_params"])
    return plants


def eval_starts(n: int, env_kwargs: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """``n`` held-out starts ``(x0 (n, 4), w0 (n, 2))`` from seeds ``EVAL_SEED + i``."""
    env = PendubotTrackEnv(**dict(env_kwargs))
    x0, w0 = np.empty((n, 4)), np.empty((n, 2))
    for i in range(n):
        _, info = env.reset(seed=EVAL_SEED + i)
        x0[i], w0[i] = info["state"], info["exo_state"]
    return x0, w0


def evaluate_starts(
    policy: Any,
    x0: np.ndarray,
    w0: np.ndarray,
    env_kwargs: Mapping[str, Any],
    plants: Sequence[PendubotParams] | None = None,
) -> dict[str, Any]:
    """Score ``policy`` from the given starts: :func:`agents.evaluation.metrics.summarize` of 30 s
    runs (the eval env's ``episode_duration``), plus the mean undiscounted return of the reward
    that ``env_kwargs`` define (the trained env version's).

    ``plants``: every start on each of these plants (instead of the env kwargs' ``params``),
    all rows in one closed loop (:func:`agents.evaluation.batch_rollout.rollout_batches`).
    """
    kw = dict(env_kwargs)
    plant_list = [kw.get("params")] if plants is None else list(plants)
    duration, dt = float(kw.get("episode_duration", 30.0)), float(kw.get("dt", 0.01))
    explicit = ("episode_duration", "dt", "params", "exo", "substeps", "tau_max")
    task_kwargs = {k: v for k, v in kw.items() if k not in explicit}
    batches = [
        start_batch(
            x0,
            w0,
            duration=duration,
            dt=dt,
            params=p,
            exo=kw.get("exo"),
            substeps=kw.get("substeps"),
            tau_max=kw.get("tau_max"),
            task_kwargs=task_kwargs,
        )
        for p in plant_list
    ]
    roll = rollout_batches(policy, batches)
    assert roll.reward is not None
    cfg = MetricsConfig()
    per = [compute_metrics(roll.trajectory(i), cfg) for i in range(len(roll.terminated))]
    out = summarize(per)
    out["mean_return"] = float(roll.reward.sum(axis=1).mean())
    return out


def checkpoint_score(rec: Mapping[str, Any]) -> tuple[float, float, float]:
    """How ``pendubot train`` ranks its held-out evaluations (an ``eval_curve.json`` record)
    for ``best_model.zip``: the success rate, then the median RMS (lower is better; none
    finite ranks last), then the return (which still ranks runs where every start fails)."""
    rms = float(rec["rms_error_median"])
    finite = -rms if math.isfinite(rms) else -math.inf
    return (float(rec["success_rate"]), finite, float(rec["mean_return"]))


class TrackingEvalCallback(BaseCallback):
    """Evaluate on the held-out starts every ``eval_freq`` env-steps; keep the best model
    (highest success rate, then lowest median RMS, then highest return).

    The SB3 ``EvalCallback`` only records the return; this one scores tracking with the
    package's metrics and logs ``eval/rms_error_median``, ``eval/success_rate``,
    ``eval/mean_return`` to the SB3 logger (TensorBoard with ``--tensorboard``).
    """

    def __init__(
        self,
        *,
        x0: np.ndarray,
        w0: np.ndarray,
        env_kwargs: Mapping[str, Any],
        eval_freq: int,
        run_dir: Path,
        save: Any,
        normalize_obs: Any,
        step_offset: int,
        t0: float,
        write_json: Any = None,
        on_eval: Callable[[dict[str, Any]], bool] | None = None,
        log: Callable[[str], None] | None = None,
        policy: Callable[[BaseAlgorithm], Any] | None = None,
        plants: Sequence[PendubotParams] | None = None,
        weights: Callable[[], AbstractContextManager[Any]] | None = None,
    ) -> None:
        super().__init__(verbose=0)
        #: ``model -> policy`` to evaluate (default: the model on raw observations)
        self.make_policy = policy
        #: ``() -> context`` in which the model holds the weights to evaluate and to save as
        #: the best model (``weight_average``'s running mean); None: its own
        self.weights = weights
        self.plants = plants
        self.x0, self.w0, self.env_kwargs = x0, w0, dict(env_kwargs)
        self.eval_freq = eval_freq
        self.run_dir = run_dir
        self.save = save
        self.normalize_obs = normalize_obs
        self.step_offset = step_offset
        self.t0 = t0
        self.write_json = write_json
        self.on_eval = on_eval
        self.log = log
        self.stopped = False
        self.curve: list[dict[str, Any]] = []
        self.best: tuple[float, float, float] | None = None
        self._last = -1

    def evaluate(self) -> dict[str, Any]:
        """One evaluation now; appended to the curve (and ``eval_curve.json``)."""
        with self.weights() if self.weights is not None else nullcontext():
            return self._evaluate()

    def _evaluate(self) -> dict[str, Any]:
        policy = (
            RawObsPolicy(self.model, self.normalize_obs)
            if self.make_policy is None
            else self.make_policy(self.model)
        )
        res = evaluate_starts(policy, self.x0, self.w0, self.env_kwargs, self.plants)
        rec = {
            "timesteps": int(self.model.num_timesteps),
            "env_steps": int(self.model.num_timesteps) + self.step_offset,
            "wall_time": time.perf_counter() - self.t0,
            "rms_error_median": res["rms_error_median"],
            "rms_error_mean": res["rms_error_mean"],
            "success_rate": res["success_rate"],
            "terminated_rate": res["terminated_rate"],
            "mean_return": res["mean_return"],
        }
        self.curve.append(rec)
        self._last = int(self.model.num_timesteps)
        for key in ("rms_error_median", "success_rate", "terminated_rate", "mean_return"):
            # an infinite RMS (no evaluation episode reached the steady-state window) is
            # logged as it is: TensorBoard stores it, and a missing point would hide it
            self.logger.record(f"eval/{key}", float(rec[key]))
        # written now at this step (as SB3's EvalCallback does), not at the next rollout's end
        self.logger.dump(int(self.model.num_timesteps))
        score = checkpoint_score(rec)
        if self.best is None or score > self.best:
            self.best = score
            self.save(self.run_dir / "best_model.zip")
        if self.write_json is not None:
            self.write_json("eval_curve.json", self.curve, indent=1)
        else:
            write_json(self.run_dir / "eval_curve.json", self.curve, indent=1)
        if self.log is not None:
            self.log(_eval_line(self.curve))
        return rec

    def resume_state(self) -> dict[str, Any]:
        """What a resumed run needs to go on with this curve (:mod:`agents.rl.checkpoint`):
        the evaluations so far and the step count of the latest."""
        return {"curve": self.curve, "last_eval": self._last}

    def restore(self, curve: Sequence[Mapping[str, Any]], last_eval: int) -> None:
        """Go on from a checkpoint's evaluations (:meth:`resume_state`): the curve, the best
        score so far and the step of the latest evaluation (so no new first evaluation).
        JSON has null for an infinite RMS (no steady state reached): read back as inf."""
        for rec in curve:
            self.curve.append({k: math.inf if v is None else v for k, v in rec.items()})
        self.best = max((checkpoint_score(r) for r in self.curve), default=None)
        self._last = int(last_eval)

    def _on_training_start(self) -> None:
        if self._last < 0:
            self.evaluate()

    def _on_step(self) -> bool:
        if self.model.num_timesteps - self._last >= self.eval_freq:
            rec = self.evaluate()
            if self.on_eval is not None and not self.on_eval(rec):
                self.stopped = True  # e.g. pendubot tune's pruner: stop this run here
                return False
        return True


def _eval_line(curve: Sequence[Mapping[str, Any]]) -> str:
    """One line for the latest evaluation: env-steps, RMS, success, env-steps/s since the
    previous evaluation (training and evaluation time)."""
    rec = curve[-1]
    rate = ""
    if len(curve) > 1:
        prev = curve[-2]
        dt = float(rec["wall_time"]) - float(prev["wall_time"])
        if dt > 0:
            rate = f", {(rec['env_steps'] - prev['env_steps']) / dt:,.0f} env-steps/s"
    return (
        f"eval @ {rec['env_steps']:,} env-steps: RMS {rec['rms_error_median']:.3g} rad, "
        f"success {rec['success_rate']:.2f}, terminated {rec['terminated_rate']:.2f}{rate}"
    )


class InterruptCallback(BaseCallback):
    """Raises the interrupt that ``stop`` recorded (:class:`agents.outputs.SafePointInterrupt`)
    at the end of an env-step, where the model, its buffers and the environments are whole,
    never inside the vectorised environment's compiled step."""

    def __init__(self, stop: SafePointInterrupt) -> None:
        super().__init__(verbose=0)
        self.stop = stop

    def _on_step(self) -> bool:
        self.stop.check()
        return True


class TqdmCallback(BaseCallback):
    """A plain ``tqdm`` progress bar: the package shows progress with ``tqdm`` everywhere
    (``pendubot compare``, ``robustness``), and SB3's own bar needs ``rich``."""

    def __init__(self) -> None:
        super().__init__(verbose=0)
        self.pbar: Any = None

    def _on_training_start(self) -> None:
        total = self.locals["total_timesteps"] - self.model.num_timesteps
        self.pbar = tqdm(total=total, unit="step", dynamic_ncols=True, file=sys.stderr)

    def _on_step(self) -> bool:
        self.pbar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.pbar.close()
