"""``pendubot train``: an RL algorithm on ``PendubotTrack-v2`` (or v1, v0), maybe expert-guided.

::

    pendubot train --algo ALGO [--env ID] [--timesteps N] [--seed S] [--n-envs K]
                   [--config FILE] [--out DIR] [--bc] [--dagger N] [--prefill N]
                   [--residual [BOUND]] [--tensorboard] [--resume] [--quiet]

``--residual [BOUND]`` trains a bounded correction of the expert's torque instead of a
policy of its own (:mod:`agents.policies.residual`; hyperparameters ``residual_ALGO.yml``), on
randomised plants and references (:class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv`).

``ALGO`` is a name of the registry :data:`agents.algos.ALGORITHMS` (``ppo``, ``sac``, ``td3``,
``tqc``, ``crossq``, ``ppo_lstm``). The hyperparameters are data: ``agents/hyperparams/ALGO.yml``
holds RL Zoo YAML entries per env id (``--env``, default ``PendubotTrack-v2``), the source of
every value in its line's comment (:mod:`agents.zoo`); the Zoo's ``rl_zoo3.train`` reads the
same files. ``--config FILE`` overrides any value: a JSON object, a YAML mapping of
hyperparameters, or a Zoo YAML file keyed by env id (such as ``pendubot tune --export``
writes), whose ``--env`` entry is taken. Its optional ``bc`` mapping overrides
``agents/hyperparams/bc.yml``. The run directory holds:

==================  ============================================================
``model.zip``       the final model, with ``pendubot.json`` metadata inside
                    (:func:`agents.policies.sb3_models.save_agent`)
``best_model.zip``  the model at the best evaluation (success rate, RMS, return)
``config.json``     algorithm, method, seed, resolved hyperparameters and their
                    sources, BC settings, versions, the command line
``env_spec.json``   env id, training and evaluation env kwargs, evaluation starts
``eval_curve.json`` one record per evaluation: env-steps (expert data included),
                    wall time, median steady-state RMS error, success rate, ...
``monitor.csv``     SB3 ``VecMonitor`` episodes with the env's info keys
``vecnormalize.pkl`` ``VecNormalize`` state for resuming with SB3 (if used)
``tb/``             TensorBoard event files (``--tensorboard``): SB3's training
                    scalars, ``rollout/ep_rew_mean`` (the episode return) and the
                    held-out ``eval/*`` (tracking RMS, success and termination
                    rates, return)
``summary.json``    steps, wall times, the final evaluation, ``interrupted``
``run_manifest.json`` the files of the run and its status (:mod:`agents.outputs`)
``checkpoint/``     while the run is under way or interrupted: what ``--resume``
                    continues from (:mod:`agents.rl.checkpoint`); removed at the end
==================  ============================================================

``--out`` must be empty unless ``--overwrite`` is given; every file is written atomically.
On Ctrl-C the model so far is saved as ``model.zip`` with a ``summary.json`` marked
interrupted, and the command exits with 130 (``docs/cli.md``); ``--resume`` continues it
from its checkpoint (``docs/sweep.md``).

Training runs on the batched :class:`agents.rl.vec_env.PendubotSB3VecEnv` without per-step info
(the env's info keys only at episode ends, for ``monitor.csv``). For SAC and TD3,
``train_freq`` and ``gradient_steps`` count env-steps: with ``n_envs`` envs,
:func:`vec_train_schedule` turns them into vector steps with the same gradient steps per
transition.

Evaluation runs on a held-out set of seeded starting states (:data:`EVAL_SEED`, the env's
default 30 s episodes at the training ``dt``) with
:func:`agents.evaluation.batch_rollout.batched_closed_loop` and scores with
:mod:`agents.evaluation.metrics`, like every other policy of the package.
"""

from __future__ import annotations

import contextlib
import importlib.util
import inspect
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize
from tqdm import tqdm

import pendubot_env
from agents.algos import get_algo
from agents.evaluation.batch_rollout import rollout_batches, start_batch
from agents.evaluation.metrics import MetricsConfig, compute_metrics, summarize
from agents.outputs import TMP_PREFIX, OutputDir, UsageError, write_json
from agents.policies.obs_history import ObservationHistory
from agents.policies.residual import (
    TRAIN_RANDOMIZATION,
    ExpertBank,
    ResidualPolicy,
    check_bound,
)
from agents.policies.sb3_models import (
    ALGOS,
    env_kwargs_to_json,
    policy_kwargs_from_json,
    save_agent,
)
from agents.rl.checkpoint import (
    CHECKPOINT_DIR,
    ResumeCheckpoint,
    check_resumable,
    load_checkpoint,
    remove_checkpoint,
)
from agents.rl.imitation import (
    BCConfig,
    CloneFineTuneCallback,
    RawObsPolicy,
    collect_transitions,
    dagger,
    make_bc_expert,
    prefill_replay_buffer,
)
from agents.rl.randomized_vec_env import RandomizedSB3VecEnv
from agents.rl.residual_env import ResidualVecEnv, zero_init_residual
from agents.rl.vec_env import PendubotSB3VecEnv
from agents.zoo import parse_entry, read_hyperparams_file
from pendubot_env import ENV_ID_V2, ENV_KWARGS
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import PendubotParams
from pendubot_env.validation import check_int, check_positive
from pendubot_env.wrappers import DomainRandomization

__all__ = [
    "EVAL_SEED",
    "HYPERPARAMS_DIR",
    "TrainOptions",
    "TrainResult",
    "TrainingInterrupted",
    "effective_timesteps",
    "load_bc_config",
    "load_hyperparams",
    "read_config",
    "train",
    "vec_train_schedule",
]

HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"


#: Seeds ``EVAL_SEED + i`` draw the held-out evaluation starts (disjoint from training seeds
#: as long as those stay below it).
EVAL_SEED = 1_000_000


#: Info keys that ``VecMonitor`` writes to ``monitor.csv`` at each episode end.
MONITOR_INFO_KEYS = ("tracking_error", "time", "termination_reason")


#: Hyperparameter keys that are ours (RL-Zoo conventions), not SB3 constructor arguments.
_META_KEYS = frozenset(
    {"n_timesteps", "n_envs", "policy", "normalize", "env_kwargs", "noise_type", "noise_std",
     "n_groups", "eval_plants", "residual_gate", "frame_stack", "env_wrapper"}
)  # fmt: skip


# ----------------------------------------------------------------------------- configuration
def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"config file not found: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path} is not valid JSON: {err}") from None
    except OSError as err:
        raise ValueError(f"cannot read {path}: {err.strerror or err}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a JSON object, got {type(data).__name__}")
    return data


def read_config(path: Path, env_id: str = ENV_ID_V2) -> dict[str, Any]:
    """The overrides of a ``--config`` file: JSON, a YAML mapping of hyperparameters, or a Zoo
    YAML file keyed by env id (its ``env_id`` entry; ``pendubot tune --export`` writes one).

    Zoo values (``policy_kwargs`` as ``"dict(...)"``, ``normalize`` as a string) are parsed
    as :func:`agents.zoo.parse_entry` does. Raises ``FileNotFoundError`` or ``ValueError``.
    """
    path = Path(path)
    if path.suffix.lower() not in (".yml", ".yaml"):
        return _read_json(path)
    entries = read_hyperparams_file(path)
    env_keys = [k for k in entries if k.startswith("PendubotTrack-")]
    if env_keys:
        if env_id not in entries:
            raise ValueError(f"{path} has entries for {env_keys}, none for {env_id} (--env)")
        return parse_entry(entries[env_id][0], f"{path}: {env_id}")
    data = {k: v for k, (v, _) in entries.items()}
    bc = data.pop("bc", None)
    out = parse_entry(data, str(path))
    if bc is not None:
        out["bc"] = bc
    return out


def load_hyperparams(
    algo: str,
    overrides: Mapping[str, Any] | None = None,
    env_id: str = ENV_ID_V2,
    *,
    residual: bool = False,
) -> tuple[dict[str, Any], dict[str, str]]:
    """The ``env_id`` entry of ``agents/hyperparams/ALGO.yml`` (RL Zoo YAML) with overrides
    (``residual_ALGO.yml`` for a residual agent, :mod:`agents.policies.residual`).

    Returns the hyperparameters (``policy_kwargs`` and ``normalize`` as data) and, per key,
    where its value comes from: the comment on its line, or "--config" for an override.
    """
    spec = get_algo(algo)
    if env_id not in ENV_KWARGS:
        raise ValueError(f"env_id must be one of {sorted(ENV_KWARGS)}, got {env_id!r}")
    path = HYPERPARAMS_DIR / (f"residual_{spec.hyperparams}" if residual else spec.hyperparams)
    if not path.is_file():
        raise ValueError(f"--residual has no hyperparameters for {spec.name} ({path.name})")
    entries = read_hyperparams_file(path)
    if env_id not in entries:
        raise ValueError(f"{path} has no entry for {env_id}; it has {sorted(entries)}")
    raw, sources = entries[env_id]
    hp = parse_entry(raw, f"{path}: {env_id}")
    sources = dict(sources)
    for key, value in (overrides or {}).items():
        hp[key] = value
        sources[key] = "--config"
    params = inspect.signature(ALGOS[spec.name].__init__).parameters
    allowed = set(params) - {"self", "env", "policy"}
    unknown = set(hp) - allowed - _META_KEYS
    if unknown:
        raise ValueError(
            f"unknown {algo} hyperparameter(s) {sorted(unknown)}; allowed: "
            f"{sorted(allowed | _META_KEYS)}"
        )
    if hp.get("policy", spec.policy) != spec.policy:
        raise ValueError(f"{spec.name}'s policy must be {spec.policy!r}, got {hp['policy']!r}")
    return hp, sources


def load_bc_config(overrides: Mapping[str, Any] | None = None) -> BCConfig:
    """``agents/hyperparams/bc.yml`` with overrides (unknown keys are errors)."""
    data = dict(read_hyperparams_file(HYPERPARAMS_DIR / "bc.yml")["bc"][0])
    data.update(overrides or {})
    return BCConfig.from_dict(data)


def _schedule(value: Any, name: str) -> Any:
    """RL-Zoo's ``"lin_X"`` linear schedule, or a number."""
    if isinstance(value, str) and value.startswith("lin_"):
        return LinearSchedule(float(value[4:]), 0.0, 1.0)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number or 'lin_<number>', got {value!r}")
    return float(value)


def _normalize_arg(value: Any) -> dict[str, bool] | None:
    if value is False or value is None:
        return None
    if value is True:
        return {"norm_obs": True, "norm_reward": True}
    if isinstance(value, dict) and set(value) <= {"norm_obs", "norm_reward"}:
        out = {"norm_obs": bool(value.get("norm_obs", True)),
               "norm_reward": bool(value.get("norm_reward", True))}  # fmt: skip
        return out if any(out.values()) else None
    raise ValueError(f"normalize must be a bool or {{norm_obs, norm_reward}}, got {value!r}")


@dataclass(frozen=True)
class TrainOptions:
    """What ``pendubot train`` does (the command-line options, validated).

    Parameters
    ----------
    algo : str
        A name of :data:`agents.algos.ALGORITHMS`.
    out : Path
        Run directory (created; it must be empty unless ``overwrite``).
    env_id : str
        The env to train on, ``PendubotTrack-v2`` (default), ``-v1`` or ``-v0``: its
        registration kwargs (the reward) and its hyperparameter entry.
    timesteps : int or None
        RL env-steps (None: the hyperparameters' ``n_timesteps``; 0 with ``bc``: BC alone).
    seed : int
    n_envs : int or None
        None: the hyperparameters' ``n_envs``.
    config : dict
        Overrides of the hyperparameters (the ``--config`` file), with an optional ``"bc"``.
    bc : bool
        Initialise the policy by behaviour cloning of the expert.
    dagger : int or None
        DAgger rounds after the first cloning (None: ``bc.yml``'s).
    prefill : int
        SAC/TD3: expert transitions written into the replay buffer before learning.
    eval_freq : int or None
        Env-steps between evaluations (None: a twentieth of the budget).
    eval_episodes : int
        Held-out starting states per evaluation.
    eval_duration : float
        Length of an evaluation episode, s (default 30, the env's; the metrics' steady-state
        window starts at 10 s, so shorter runs score ``inf``: for smoke tests only).
    tensorboard : bool
        Write TensorBoard event files to ``out/tb``.
    progress_bar : bool
        A progress bar and one line per evaluation on stderr (``--quiet`` turns both off).
    threads : int
        ``torch.set_num_threads`` (default 1).
    method : str or None
        Name recorded in the metadata (default: algo, "bc+algo" or "bc").
    overwrite : bool
        Replace a previous run in ``out`` (the files its manifest lists; see
        :class:`agents.outputs.OutputDir`). Without it a non-empty ``out`` is an error.
    residual : float or None
        Train a residual agent over the expert (:mod:`agents.policies.residual`) whose correction is
        bounded by this many N m (``--residual [BOUND]``), on randomised plants and
        references (:class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv`); None: no.
    resume : bool
        Continue the run in ``out`` from its checkpoint (:mod:`agents.rl.checkpoint`): the
        model, its optimiser, the ``VecNormalize`` statistics, the replay buffer, the step
        count and the evaluation curve; without a checkpoint the run starts afresh there.
    """

    algo: str
    out: Path
    env_id: str = ENV_ID_V2
    timesteps: int | None = None
    seed: int = 0
    n_envs: int | None = None
    config: dict[str, Any] = field(default_factory=dict)
    bc: bool = False
    dagger: int | None = None
    prefill: int = 0
    eval_freq: int | None = None
    eval_episodes: int = 8
    eval_duration: float = 30.0
    tensorboard: bool = False
    progress_bar: bool = True
    threads: int = 1
    method: str | None = None
    overwrite: bool = False
    residual: float | None = None
    resume: bool = False

    def __post_init__(self) -> None:
        spec = get_algo(self.algo)
        if self.residual is not None:
            check_bound(self.residual)
            if spec.actor not in ("gaussian", "squashed"):
                raise ValueError(
                    f"--residual needs a gaussian or squashed actor (ppo, sac, tqc, crossq), "
                    f"not {spec.name}"
                )
            if self.bc or self.prefill:
                raise ValueError("--residual cannot be combined with --bc or --prefill")
        if self.env_id not in ENV_KWARGS:
            raise ValueError(f"env_id must be one of {sorted(ENV_KWARGS)}, got {self.env_id!r}")
        if self.timesteps is not None:
            check_int(self.timesteps, "timesteps", minimum=0)
            if self.timesteps == 0 and not self.bc:
                raise ValueError("timesteps = 0 only makes sense with bc (BC alone)")
        if not isinstance(self.seed, int) or not 0 <= self.seed < EVAL_SEED:
            raise ValueError(f"seed must be an integer in [0, {EVAL_SEED}), got {self.seed!r}")
        if self.n_envs is not None:
            check_int(self.n_envs, "n_envs")
        if self.dagger is not None:
            check_int(self.dagger, "dagger", minimum=0)
            if not self.bc:
                raise ValueError("dagger needs bc (--dagger N refines a --bc policy)")
        check_int(self.prefill, "prefill", minimum=0)
        if self.prefill and not spec.replay_buffer:
            raise ValueError(
                f"prefill needs an off-policy algorithm (one with a replay buffer), not {spec.name}"
            )
        if self.bc and not spec.supports_bc:
            raise ValueError(f"--bc does not support {spec.name} (a {spec.actor} actor)")
        if self.eval_freq is not None:
            check_int(self.eval_freq, "eval_freq")
        check_int(self.eval_episodes, "eval_episodes")
        check_positive(self.eval_duration, "eval_duration")
        check_int(self.threads, "threads")
        _check_resume_options(self)
        if self.tensorboard and importlib.util.find_spec("tensorboard") is None:
            raise ValueError(
                "--tensorboard needs the tensorboard package (pip install tensorboard)"
            )

    @property
    def method_name(self) -> str:
        """``ppo``, ``bc+ppo``, ``bc`` (BC alone), ``sac+prefill``, ... unless given."""
        if self.method is not None:
            return self.method
        if self.bc and self.timesteps == 0:
            return "bc"
        if self.residual is not None:
            return f"residual+{self.algo}"
        name = f"bc+{self.algo}" if self.bc else self.algo
        return f"{name}+prefill" if self.prefill else name


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` returns (also written to ``RUN/summary.json``).

    ``interrupted`` is true for a run stopped by Ctrl-C (:class:`TrainingInterrupted`):
    ``final_eval`` is then the last evaluation made (empty if none was), not a new one.
    """

    run_dir: Path
    model_path: Path
    rl_env_steps: int
    expert_env_steps: int
    wall_time: float
    bc_wall_time: float
    final_eval: dict[str, Any]
    eval_curve: list[dict[str, Any]]
    interrupted: bool = False


# ------------------------------------------------------------------------------- evaluation
def residual_eval_plants(n: int, params: PendubotParams) -> list[PendubotParams]:
    """The held-out plants of a residual run: ``params`` and ``n`` plants drawn by
    :class:`pendubot_env.wrappers.DomainRandomization` with the training ranges
    (:data:`agents.policies.residual.TRAIN_RANDOMIZATION`) from seed :data:`EVAL_SEED`."""
    check_int(n, "eval_plants", minimum=0)
    dr = DomainRandomization(
        PendubotTrackEnv(params=params), scale_ranges=TRAIN_RANDOMIZATION["scale_ranges"],
        value_ranges=TRAIN_RANDOMIZATION["value_ranges"],
    )  # fmt: skip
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
            x0, w0, duration=duration, dt=dt, params=p, exo=kw.get("exo"),
            substeps=kw.get("substeps"), tau_max=kw.get("tau_max"), task_kwargs=task_kwargs,
        )
        for p in plant_list
    ]  # fmt: skip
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
        self, *, x0: np.ndarray, w0: np.ndarray, env_kwargs: Mapping[str, Any], eval_freq: int,
        run_dir: Path, save: Any, normalize_obs: Any, step_offset: int, t0: float,
        write_json: Any = None, on_eval: Callable[[dict[str, Any]], bool] | None = None,
        log: Callable[[str], None] | None = None,
        policy: Callable[[BaseAlgorithm], Any] | None = None,
        plants: Sequence[PendubotParams] | None = None,
    ) -> None:  # fmt: skip
        super().__init__(verbose=0)
        #: ``model -> policy`` to evaluate (default: the model on raw observations)
        self.make_policy = policy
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
        policy = (
            RawObsPolicy(self.model, self.normalize_obs) if self.make_policy is None
            else self.make_policy(self.model)
        )  # fmt: skip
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


# ---------------------------------------------------------------------------------- training
def vec_train_schedule(train_freq: Any, gradient_steps: Any, n_envs: int) -> tuple[Any, Any]:
    """SAC/TD3's ``(train_freq, gradient_steps)`` per vector step from those per env-step.

    SB3 counts ``train_freq`` in vector steps (``n_envs`` transitions each), so the same
    numbers with more envs would give ``1/n_envs`` of the gradient steps per transition.
    An integer ``train_freq`` of ``f`` env-steps becomes ``max(1, round(f / n_envs))`` vector
    steps and ``gradient_steps`` ``g`` becomes ``max(1, round(g * f' n_envs / f))``, so that
    ``gradient_steps / (train_freq n_envs)`` stays ``g / f`` (up to the rounding). A
    ``[n, "episode"]`` frequency, a ``[n, "step"]`` one (scaled as an integer) and
    ``gradient_steps = -1`` (as many as collected) are handled; ``n_envs = 1`` changes
    nothing.

    Examples
    --------
    >>> vec_train_schedule(8, 8, 1), vec_train_schedule(8, 8, 4), vec_train_schedule(8, 8, 64)
    ((8, 8), (2, 8), (1, 64))
    """
    n = check_int(n_envs, "n_envs")
    freq, unit = train_freq, None
    if isinstance(train_freq, list | tuple):
        if len(train_freq) != 2 or train_freq[1] not in ("step", "episode"):
            raise ValueError(f"train_freq: must be int or [n, 'step'|'episode'], not {train_freq}")
        freq, unit = train_freq
        if unit == "episode":
            return tuple(train_freq), gradient_steps
    f = check_int(freq, "train_freq")
    if n == 1:
        return (f if unit is None else (f, unit)), gradient_steps
    f_vec = max(1, round(f / n))
    g = gradient_steps
    if g != -1:
        g = max(1, round(check_int(g, "gradient_steps") * f_vec * n / f))
    return (f_vec if unit is None else (f_vec, unit)), g


def _off_policy_schedule(algo: str, hp: Mapping[str, Any], n_envs: int) -> dict[str, Any]:
    """Off-policy: the ``train_freq`` and ``gradient_steps`` SB3 gets (empty on-policy)."""
    if not get_algo(algo).replay_buffer:
        return {}
    sig = inspect.signature(ALGOS[algo].__init__).parameters
    tf = hp.get("train_freq", sig["train_freq"].default)
    gs = hp.get("gradient_steps", sig["gradient_steps"].default)
    f, g = vec_train_schedule(tf, gs, n_envs)
    return {"train_freq": list(f) if isinstance(f, tuple) else f, "gradient_steps": g}


def build_model(
    algo: str, hp: Mapping[str, Any], venv: VecEnv, seed: int, tb_dir: str | None
) -> BaseAlgorithm:
    """The SB3 model of ``algo`` on ``venv`` from resolved hyperparameters ``hp`` (what
    :func:`load_hyperparams` returns): schedules, the off-policy schedule per env count and
    the action noise built from their plain-data form."""
    kwargs = {k: v for k, v in hp.items() if k not in _META_KEYS}
    kwargs.update(_off_policy_schedule(algo, hp, venv.num_envs))
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = _schedule(kwargs["learning_rate"], "learning_rate")
    if "clip_range" in kwargs:
        kwargs["clip_range"] = _schedule(kwargs["clip_range"], "clip_range")
    if isinstance(kwargs.get("train_freq"), list | tuple):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    kwargs["policy_kwargs"] = policy_kwargs_from_json(kwargs.get("policy_kwargs") or {})
    noise = hp.get("noise_type")
    if noise is not None:
        if noise != "normal":
            raise ValueError(f"noise_type must be 'normal', got {noise!r}")
        std = float(hp.get("noise_std", 0.1))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(1), np.full(1, std))
    return ALGOS[algo](
        get_algo(algo).policy, venv, seed=seed, device="cpu", tensorboard_log=tb_dir, verbose=0,
        **kwargs,
    )  # fmt: skip


class TrainingInterrupted(KeyboardInterrupt):
    """Raised by :func:`train` on ``KeyboardInterrupt`` (SIGINT, Ctrl-C), *after* the model
    trained so far, ``vecnormalize.pkl``, ``monitor.csv`` and a ``summary.json`` marked
    ``"interrupted": true`` were written.

    A ``KeyboardInterrupt``, so that an interrupted script still stops; ``result`` holds
    what was saved.
    """

    def __init__(self, result: TrainResult) -> None:
        super().__init__(f"training interrupted after {result.rl_env_steps} RL env-steps")
        self.result = result


def effective_timesteps(algo: str, timesteps: int, n_envs: int, hp: Mapping[str, Any]) -> int:
    """The env-steps ``model.learn(timesteps)`` really runs.

    The on-policy algorithms (PPO, RecurrentPPO) collect whole rollouts of ``n_steps`` per
    env, so they run ``timesteps`` rounded up to a multiple of ``n_steps * n_envs``; the
    off-policy ones round up to a multiple of ``n_envs``.
    """
    if timesteps <= 0:
        return 0
    if get_algo(algo).replay_buffer:
        unit = n_envs
    else:
        default = inspect.signature(ALGOS[algo].__init__).parameters["n_steps"].default
        unit = n_envs * int(hp.get("n_steps", default))
    return -(-timesteps // unit) * unit


def _setup_error(err: BaseException, what: str) -> UsageError:
    return UsageError(f"{what}: {err}")


def train(
    opts: TrainOptions,
    argv: Sequence[str] | None = None,
    *,
    on_eval: Callable[[dict[str, Any]], bool] | None = None,
    callbacks: Sequence[BaseCallback] = (),
) -> TrainResult:
    """Train (and/or clone) one agent into ``opts.out``; see the module docstring.

    ``on_eval``, if given, is called with each evaluation's record (an ``eval_curve.json``
    entry) after the first; returning ``False`` stops the training there (``pendubot tune``
    prunes trials this way). The run is then saved as at its planned end. ``callbacks``
    are more SB3 callbacks for ``model.learn`` (``pendubot sweep``'s wall-clock budget and
    stop request); one returning ``False`` ends the training as at its planned end too.

    Everything the run needs (the output directory, the hyperparameters, the BC settings,
    the env and the SB3 model) is checked and built before the first file is written; a
    problem is a :class:`agents.outputs.UsageError` (a ``ValueError``) and leaves nothing
    behind. Every file is written atomically (:mod:`agents.outputs`).

    Raises
    ------
    UsageError
        A bad option, hyperparameter or output directory (not empty without
        ``opts.overwrite``: see :class:`agents.outputs.OutputDir`).
    TrainingInterrupted
        On ``KeyboardInterrupt``, once the model so far and the summary are saved.
    """
    th.set_num_threads(opts.threads)
    out_dir = OutputDir(opts.out, command="train", overwrite=opts.overwrite,
                        argv=["train", *(argv or [])], resume=opts.resume)  # fmt: skip
    out = out_dir.path
    if opts.resume:
        check_resumable(out)
    cfg = dict(opts.config)
    bc_over = cfg.pop("bc", None) or {}
    try:
        hp, sources = load_hyperparams(
            opts.algo, cfg, opts.env_id, residual=opts.residual is not None
        )
        bc_cfg = load_bc_config(bc_over)
        if opts.dagger is not None:
            bc_cfg = BCConfig.from_dict({**asdict(bc_cfg), "dagger_iterations": opts.dagger})
    except (ValueError, TypeError) as err:
        raise UsageError(str(err)) from None
    n_envs = int(opts.n_envs or hp.get("n_envs", 1))
    timesteps = int(hp["n_timesteps"] if opts.timesteps is None else opts.timesteps)
    if opts.bc and bc_cfg.finetune_learning_rate is not None and "learning_rate" not in cfg:
        hp["learning_rate"] = bc_cfg.finetune_learning_rate
        sources["learning_rate"] = "bc.yml: finetune_learning_rate (fine-tuning a clone)"
    # the env id's registration kwargs (v1, v2: its reward), then the entry's and --config's
    train_kwargs = {**ENV_KWARGS[opts.env_id], **dict(hp.get("env_kwargs") or {})}
    eval_kwargs = {k: v for k, v in train_kwargs.items() if k != "episode_duration"}
    if opts.eval_duration != 30.0:
        eval_kwargs["episode_duration"] = opts.eval_duration
    try:
        history = ObservationHistory.from_hyperparams(hp, float(train_kwargs.get("dt", 0.01)))
    except (ValueError, TypeError) as err:
        raise UsageError(f"observation history: {err}") from None
    if history is not None:
        # the expert's data, the residual's inputs and an LSTM's state are all the env's
        # six observations: a history on top of them is not built
        other = [
            flag
            for flag, on in (
                ("--bc", opts.bc),
                ("--dagger", opts.dagger is not None),
                ("--prefill", bool(opts.prefill)),
                ("--residual", opts.residual is not None),
                (f"--algo {opts.algo}", get_algo(opts.algo).actor == "recurrent"),
            )
            if on
        ]
        if other:
            raise UsageError(f"frame_stack/env_wrapper cannot be combined with {other[0]}")
    if opts.prefill and "learning_starts" not in cfg:
        hp["learning_starts"] = 0
        sources["learning_starts"] = "ours: expert-prefilled runs learn from the first step"

    t0 = time.perf_counter()
    eval_plants: list[PendubotParams] | None = None
    try:
        # no per-step info (10-30x faster at 256 envs); the monitor's keys at episode ends
        base: PendubotSB3VecEnv | RandomizedSB3VecEnv
        inner: VecEnv
        if opts.residual is None:
            base = inner = PendubotSB3VecEnv(
                n_envs, full_info=False, episode_info=True, **train_kwargs
            )
        else:
            base = RandomizedSB3VecEnv(
                n_envs, n_groups=int(hp.get("n_groups", 8)), full_info=False,
                episode_info=True, **TRAIN_RANDOMIZATION, **train_kwargs,
            )  # fmt: skip
            inner = ResidualVecEnv(base, opts.residual, gate=hp.get("residual_gate"))
            eval_plants = residual_eval_plants(int(hp.get("eval_plants", 4)), base.template.params)
        if history is not None:
            inner = history.wrap_inner(inner)  # the integral, under the monitor
        eval_env = PendubotTrackEnv(**eval_kwargs)
        eval_env.close()
    except (ValueError, TypeError) as err:
        raise _setup_error(err, "env_kwargs") from None
    # the monitor file is attached once the run directory exists (below)
    venv: VecEnv = VecMonitor(inner, None, info_keywords=MONITOR_INFO_KEYS)
    monitor = venv
    try:
        norm = _normalize_arg(hp.get("normalize"))
        if norm is not None:
            venv = VecNormalize(
                venv, gamma=float(hp.get("gamma", 0.99)), norm_obs=norm["norm_obs"],
                norm_reward=norm["norm_reward"],
            )  # fmt: skip
        vn = venv if isinstance(venv, VecNormalize) else None
        if history is not None:
            venv = history.wrap_outer(venv)  # the frame stack, over the normalisation
        tb_dir = str(out / "tb") if opts.tensorboard else None
        model = build_model(opts.algo, hp, venv, opts.seed, tb_dir)
        if opts.residual is not None:
            zero_init_residual(model)  # the untrained residual agent is the expert
    except (ValueError, TypeError, AssertionError) as err:
        venv.close()
        raise _setup_error(err, f"invalid {opts.algo} hyperparameters") from None
    model, resumed = _resumed_model(opts, out, model, vn)
    if resumed is not None:
        t0 -= float(resumed["wall_time"])  # the wall time counts the training before too
    normalize_obs = vn.normalize_obs if vn is not None and vn.norm_obs else None
    effective = effective_timesteps(opts.algo, timesteps, n_envs, hp)
    if effective > timesteps > 0:
        print(
            f"pendubot train: note: {opts.algo} runs whole rollouts: {effective} env-steps "
            f"instead of {timesteps}", file=sys.stderr,
        )  # fmt: skip
    eval_freq = opts.eval_freq or max(n_envs, effective // 20)

    expert_steps = 0 if resumed is None else int(resumed["expert_env_steps"])
    curve: list[dict[str, Any]] = []

    def save(path: Path) -> Path:
        extra = {"method": opts.method_name, "seed": opts.seed, "rl_env_steps":
                 int(model.num_timesteps), "expert_env_steps": expert_steps}  # fmt: skip
        out_dir.register(path.name)
        return save_agent(
            model, path, algo=opts.algo, env_kwargs=train_kwargs,
            obs_rms=vn.obs_rms if vn is not None and vn.norm_obs else None,
            clip_obs=vn.clip_obs if vn is not None else 10.0,
            epsilon=vn.epsilon if vn is not None else 1e-8, extra=extra, env_id=opts.env_id,
            residual_bound=opts.residual, residual_gate=hp.get("residual_gate"),
            observation_history=history,
        )  # fmt: skip

    eval_policy: Callable[[BaseAlgorithm], Any] | None = None
    if opts.residual is not None:
        tau_max = float(base.template.tau_max)
        expert = ExpertBank(float(base.template.dt), tau_max).expert(base.template.exo.alpha)
        bound, gate = opts.residual, hp.get("residual_gate")

        def eval_policy(m: BaseAlgorithm) -> Any:
            return ResidualPolicy(RawObsPolicy(m, normalize_obs), bound, expert, tau_max, gate)

    elif history is not None:

        def eval_policy(m: BaseAlgorithm) -> Any:
            return RawObsPolicy(m, normalize_obs, history=history)

    with out_dir:
        monitor_tmp = out / (TMP_PREFIX + "monitor.csv")
        out_dir.register("monitor.csv")
        assert isinstance(monitor, VecMonitor)
        monitor.results_writer = ResultsWriter(
            str(monitor_tmp), header={"t_start": monitor.t_start, "env_id": opts.env_id},
            extra_keys=MONITOR_INFO_KEYS,
        )  # fmt: skip
        if opts.tensorboard:
            out_dir.register("tb")
        interrupted = False
        bc_time = 0.0
        cb: TrackingEvalCallback | None = None
        ckpt: ResumeCheckpoint | None = None
        try:
            try:
                bc_logs: list[dict[str, float]] = []
                data = None
                x0, w0 = eval_starts(opts.eval_episodes, eval_kwargs)
                run_config: dict[str, Any] = {
                    "hp": hp, "sources": sources, "bc_cfg": bc_cfg, "n_envs": n_envs,
                    "timesteps": timesteps, "argv": argv, "train_kwargs": train_kwargs,
                    "eval_kwargs": eval_kwargs, "x0": x0, "w0": w0,
                }  # fmt: skip
                _write_config(out_dir, opts, bc_logs=bc_logs, **run_config)
                if opts.bc:
                    data, bc_logs = dagger(model, bc_cfg, seed=opts.seed,
                                           env_kwargs=train_kwargs, vec_normalize=vn)  # fmt: skip
                    expert_steps += data.env_steps
                    if vn is not None and bc_cfg.freeze_normalization:
                        vn.training = False  # the clone's inputs and reward scale stay fixed
                    _write_config(out_dir, opts, bc_logs=bc_logs, **run_config)
                if opts.prefill and resumed is None:  # a resumed buffer holds the expert's
                    assert isinstance(model, OffPolicyAlgorithm)
                    if data is None or len(data) < opts.prefill:
                        dt = float(train_kwargs.get("dt", 0.01))
                        assert isinstance(base, PendubotSB3VecEnv)
                        tau_max = float(base.batch.params.tau_max)
                        expert = make_bc_expert(bc_cfg, dt=dt, tau_max=tau_max)
                        steps = math.ceil(opts.prefill / bc_cfg.n_envs)
                        data = collect_transitions(
                            expert, n_envs=bc_cfg.n_envs, steps_per_env=steps,
                            seed=opts.seed + 500_000, env_kwargs=train_kwargs,
                            action_noise=bc_cfg.action_noise,
                        )  # fmt: skip
                        expert_steps += data.env_steps
                    prefill_replay_buffer(model, _head(data, opts.prefill))
                bc_time = time.perf_counter() - t0
                cb = TrackingEvalCallback(
                    x0=x0, w0=w0, env_kwargs=eval_kwargs, eval_freq=eval_freq, run_dir=out,
                    save=save, normalize_obs=normalize_obs, step_offset=expert_steps, t0=t0,
                    write_json=out_dir.write_json, on_eval=on_eval,
                    log=_tqdm_line if opts.progress_bar else None, policy=eval_policy,
                    plants=eval_plants,
                )  # fmt: skip
                _restore_eval(cb, resumed)
                curve = cb.curve
                remaining = timesteps - (0 if resumed is None else int(model.num_timesteps))
                if timesteps > 0 and remaining > 0:
                    ckpt = _checkpointer(out_dir, eval_freq, cb, vn, lambda: expert_steps, t0)
                    learn_cbs: list[BaseCallback] = [cb, ckpt, *callbacks]
                    if data is not None and opts.bc and _fine_tunes(opts.algo, bc_cfg):
                        learn_cbs.append(CloneFineTuneCallback(
                            data, normalize_obs, critic_warmup_steps=bc_cfg.critic_warmup_steps,
                            bc_coef=bc_cfg.finetune_bc_coef,
                            anneal_steps=bc_cfg.finetune_bc_anneal_steps,
                            batch_size=bc_cfg.batch_size, seed=opts.seed,
                        ))  # fmt: skip
                    if opts.progress_bar:
                        learn_cbs.append(TqdmCallback())
                    model.learn(remaining, callback=CallbackList(learn_cbs), tb_log_name="run",
                                reset_num_timesteps=resumed is None)  # fmt: skip
                else:
                    model.set_logger(Logger(folder=None, output_formats=[]))
                    cb.init_callback(model)
            except KeyboardInterrupt:
                interrupted = True
                if ckpt is not None:
                    ckpt.interrupted()
            stopped = cb is not None and cb.stopped
            final = cb.evaluate() if cb is not None and not (interrupted or stopped) else None
            if final is None and curve:
                final = curve[-1]
            wall = time.perf_counter() - t0
            model_path = save(out / "model.zip")
            if vn is not None:
                with out_dir.file("vecnormalize.pkl") as tmp:
                    vn.save(str(tmp))
            venv.close()  # closes the monitor file
            os.replace(monitor_tmp, out / "monitor.csv")
        except BaseException:
            with contextlib.suppress(Exception):
                venv.close()
            monitor_tmp.unlink(missing_ok=True)
            raise
        result = TrainResult(
            run_dir=out, model_path=model_path, rl_env_steps=int(model.num_timesteps),
            expert_env_steps=expert_steps, wall_time=wall, bc_wall_time=bc_time,
            final_eval=final or {}, eval_curve=curve, interrupted=interrupted,
        )  # fmt: skip
        summary = {k: v for k, v in asdict(result).items() if k not in ("run_dir", "model_path")}
        summary["model_path"] = str(model_path)
        out_dir.write_json("summary.json", summary, indent=1)
        if interrupted:
            raise TrainingInterrupted(result)
        _drop_checkpoint(out_dir)
    return result


# ---------------------------------------------------------------------------------- resuming
# (agents.rl.checkpoint writes and reads the checkpoint; these are the few hooks of train())
def _check_resume_options(opts: TrainOptions) -> None:
    if opts.resume and opts.overwrite:
        raise ValueError("resume and overwrite exclude each other (--resume, --overwrite)")
    if opts.resume and opts.bc:
        raise ValueError("resume does not support bc (the clone's data is not checkpointed)")


def _resumed_model(
    opts: TrainOptions, out: Path, model: BaseAlgorithm, vn: VecNormalize | None
) -> tuple[BaseAlgorithm, dict[str, Any] | None]:
    """``opts.resume``: the checkpoint's model and the run's saved state (or ``model``, None)."""
    got = load_checkpoint(out, model, vn) if opts.resume else None
    return (model, None) if got is None else got


def _restore_eval(cb: TrackingEvalCallback, state: Mapping[str, Any] | None) -> None:
    """The evaluations made before the interruption (no new first evaluation)."""
    if state is None:
        return
    for rec in state["curve"]:  # JSON has null for an infinite RMS (no steady state reached)
        cb.curve.append({k: math.inf if v is None else v for k, v in rec.items()})
    cb.best = max((checkpoint_score(r) for r in cb.curve), default=None)
    cb._last = int(state["last_eval"])


def _checkpointer(
    out_dir: OutputDir, every: int, cb: TrackingEvalCallback, vn: VecNormalize | None,
    expert_steps: Callable[[], int], t0: float,
) -> ResumeCheckpoint:  # fmt: skip
    """The checkpoint callback: every ``every`` env-steps, with the evaluation state."""

    def state() -> dict[str, Any]:
        return {"expert_env_steps": expert_steps(), "wall_time": time.perf_counter() - t0,
                "curve": cb.curve, "last_eval": cb._last}  # fmt: skip

    out_dir.register(CHECKPOINT_DIR)
    return ResumeCheckpoint(out_dir.path, every, state, vn)


def _drop_checkpoint(out_dir: OutputDir) -> None:
    """A complete run needs no checkpoint (the replay buffer is large): removed, unlisted."""
    if CHECKPOINT_DIR in out_dir.files:
        remove_checkpoint(out_dir.path)
        out_dir.files.remove(CHECKPOINT_DIR)


def _fine_tunes(algo: str, bc_cfg: BCConfig) -> bool:
    """Whether PPO fine-tuning of a clone needs :class:`CloneFineTuneCallback`."""
    active = bc_cfg.critic_warmup_steps > 0 or bc_cfg.finetune_bc_coef > 0.0
    return active and get_algo(algo).actor == "gaussian"


def _tqdm_line(line: str) -> None:
    """A line on stderr above the progress bar (``tqdm.write`` keeps the bar intact)."""
    tqdm.write(line, file=sys.stderr)


def _head(data: Any, n: int) -> Any:
    """The first ``n`` transitions (all if fewer)."""
    if len(data) <= n:
        return data
    fields = ("obs", "next_obs", "actions", "labels", "rewards", "dones", "timeouts")
    kw = {f: getattr(data, f)[:n] for f in fields}
    return type(data)(**kw, env_steps=data.env_steps, n_envs=data.n_envs)


def _write_config(
    out: OutputDir, opts: TrainOptions, *, hp: Mapping[str, Any], sources: Mapping[str, str],
    bc_cfg: BCConfig, bc_logs: list[dict[str, float]], n_envs: int, timesteps: int,
    argv: Sequence[str] | None, train_kwargs: Mapping[str, Any], eval_kwargs: Mapping[str, Any],
    x0: np.ndarray, w0: np.ndarray,
) -> None:  # fmt: skip
    config = {
        "algo": opts.algo,
        "env_id": opts.env_id,
        "method": opts.method_name,
        "seed": opts.seed,
        "timesteps": timesteps,
        "n_envs": n_envs,
        "bc": opts.bc,
        "prefill": opts.prefill,
        "residual_bound": opts.residual,
        "hyperparams": dict(hp),
        "sources": dict(sources),
        # SAC/TD3: train_freq and gradient_steps per vector step, as SB3 got them
        "vec_schedule": _off_policy_schedule(opts.algo, hp, n_envs),
        "bc_config": asdict(bc_cfg) if (opts.bc or opts.prefill) else None,
        "bc_log": bc_logs,
        "threads": opts.threads,
        "command": ["pendubot", "train", *(argv or [])],
        "versions": {
            "pendubot": pendubot_env.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "torch": th.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
    }
    out.write_json("config.json", config, indent=1)
    spec = {
        "env_id": opts.env_id,
        "train_env_kwargs": env_kwargs_to_json(train_kwargs),
        "eval_env_kwargs": env_kwargs_to_json(eval_kwargs),
        "eval_seeds": [EVAL_SEED, EVAL_SEED + len(x0) - 1],
        "eval_x0": x0.tolist(),
        "eval_w0": w0.tolist(),
    }
    out.write_json("env_spec.json", spec, indent=1)
