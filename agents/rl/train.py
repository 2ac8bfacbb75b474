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

=====================  ============================================================
``model.zip``          the final model, with ``pendubot.json`` metadata inside
                       (:func:`agents.policies.sb3_models.save_agent`)
``best_model.zip``     the model at the best evaluation (success rate, RMS, return)
``config.json``        algorithm, method, seed, resolved hyperparameters and their
                       sources, BC settings, versions, the command line
``env_spec.json``      env id, training and evaluation env kwargs, evaluation starts
``eval_curve.json``    one record per evaluation: env-steps (expert data included),
                       wall time, median steady-state RMS error, success rate, ...
``monitor.csv``        SB3 ``VecMonitor`` episodes with the env's info keys
``vecnormalize.pkl``   ``VecNormalize`` state for resuming with SB3 (if used)
``tb/``                TensorBoard event files (``--tensorboard``): SB3's training
                       scalars, ``rollout/ep_rew_mean`` (the episode return) and the
                       held-out ``eval/*`` (tracking RMS, success and termination
                       rates, return)
``summary.json``       steps, wall times, the final evaluation, ``interrupted``
``run_manifest.json``  the files of the run and its status (:mod:`agents.outputs`)
``checkpoint/``        while the run is under way or interrupted: what ``--resume``
                       continues from (:mod:`agents.rl.checkpoint`); removed at the end
=====================  ============================================================

``--out`` must be empty unless ``--overwrite`` (or ``--resume``) is given; every file is
written atomically. On Ctrl-C (SIGTERM, SIGHUP) the model so far is saved as ``model.zip``
with a ``summary.json`` marked interrupted, and the command exits with 130 (``docs/cli.md``);
``--resume`` continues it from its checkpoint (``docs/sweep.md``). During the learning the
interrupt is raised at the end of an env-step (:class:`agents.outputs.SafePointInterrupt`),
never inside the environment's compiled kernels; a second Ctrl-C stops at once.

Training runs on the batched :class:`agents.rl.vec_env.PendubotSB3VecEnv` without per-step info
(the env's info keys only at episode ends, for ``monitor.csv``); with the ``domain_randomization``
hyperparameter (any algorithm; :class:`agents.rl.randomized_vec_env.TrainingRandomization`) on
:class:`agents.rl.randomized_vec_env.RandomizedSB3VecEnv`, randomised plants and references,
and evaluated on held-out randomised plants too. For SAC and TD3,
``train_freq`` and ``gradient_steps`` count env-steps: with ``n_envs`` envs,
:func:`agents.rl.config.vec_train_schedule` turns them into vector steps with the same gradient
steps per transition.

Evaluation runs on a held-out set of seeded starting states
(:data:`agents.rl.callbacks.EVAL_SEED`, the env's default 30 s episodes at the training ``dt``) with
:func:`agents.evaluation.batch_rollout.batched_closed_loop` and scores with
:mod:`agents.evaluation.metrics`, like every other policy of the package.

:func:`train` is a sequence of named steps, as the RL Zoo's ``ExperimentManager`` is
(``setup_experiment``, ``create_envs``, ``learn``, ``save_trained_model``): resolve the
configuration (:func:`agents.rl.config.resolve_config`), make the envs (:func:`make_envs`) and
the model (:func:`make_model`; with ``--resume``, the checkpoint's), then, in the run
directory, pretrain (BC, DAgger, the replay-buffer prefill), make the callbacks (the
evaluation, the checkpoint of :mod:`agents.rl.checkpoint`, the caller's), learn, save and
summarise. The options and the hyperparameters are :mod:`agents.rl.config`'s, the held-out
evaluation and its callbacks :mod:`agents.rl.callbacks`'.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import pickle
import platform
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize
from tqdm import tqdm

import pendubot_env
from agents.algos import get_algo
from agents.outputs import OutputDir, SafePointInterrupt, UsageError, is_interrupt
from agents.policies.residual import TRAIN_RANDOMIZATION, ExpertBank, ResidualPolicy
from agents.policies.sb3_models import ALGOS, env_kwargs_to_json, save_agent
from agents.rl import callbacks
from agents.rl.callbacks import (
    EVAL_SEED,
    InterruptCallback,
    TqdmCallback,
    TrackingEvalCallback,
    eval_starts,
    residual_eval_plants,
)
from agents.rl.checkpoint import (
    CHECKPOINT_DIR,
    ResumeCheckpoint,
    ResumeState,
    check_resumable,
    load_checkpoint,
    remove_checkpoint,
)
from agents.rl.config import (
    RunConfig,
    TrainOptions,
    effective_timesteps,
    model_kwargs,
    normalization,
    off_policy_schedule,
    resolve_config,
    update_to_data,
)
from agents.rl.curriculum import ToleranceCurriculum
from agents.rl.exploration import EntropyAnneal, ExplorationAnneal
from agents.rl.imitation import (
    BCConfig,
    CloneFineTuneCallback,
    RawObsPolicy,
    Transitions,
    collect_transitions,
    dagger,
    make_bc_expert,
    prefill_replay_buffer,
)
from agents.rl.randomized_vec_env import RandomizedSB3VecEnv
from agents.rl.residual_env import ResidualVecEnv, zero_init_residual
from agents.rl.vec_env import PendubotSB3VecEnv
from agents.rl.weight_average import WeightAverage
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import PendubotParams

__all__ = [
    "MONITOR_INFO_KEYS",
    "Envs",
    "TrainResult",
    "TrainingInterrupted",
    "build_model",
    "make_envs",
    "make_model",
    "train",
]

#: Info keys that ``VecMonitor`` writes to ``monitor.csv`` at each episode end.
MONITOR_INFO_KEYS = ("tracking_error", "time", "termination_reason")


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


# ------------------------------------------------------------------------------- the envs
@dataclass
class Envs:
    """What :func:`make_envs` builds: the env the model trains on and the layers under it.

    Attributes
    ----------
    base : PendubotSB3VecEnv or RandomizedSB3VecEnv
        The batched training env (its plant and control period make the experts).
    monitor : VecMonitor
        Over ``base`` (and a residual agent's or an observation history's inner wrapper): the
        episodes of ``monitor.csv``.
    venv : VecEnv
        What the model trains on: ``monitor``, normalised (``vn``) and frame-stacked as the
        hyperparameters ask.
    vn : VecNormalize or None
        The normalisation, if any (saved as ``vecnormalize.pkl``).
    eval_plants : list of PendubotParams or None
        The held-out plants of a residual run and of one with ``domain_randomization``
        (:func:`agents.rl.callbacks.eval_plants`); None: the evaluation env's plant alone.
    """

    base: PendubotSB3VecEnv | RandomizedSB3VecEnv
    monitor: VecMonitor
    venv: VecEnv
    vn: VecNormalize | None
    eval_plants: list[PendubotParams] | None

    @property
    def normalize_obs(self) -> Callable[[Any], Any] | None:
        """The normalisation of the policy's observations (None: it sees them raw)."""
        vn = self.vn
        return vn.normalize_obs if vn is not None and vn.norm_obs else None


def make_envs(opts: TrainOptions, run: RunConfig) -> Envs:
    """The second step of a run: the training env, its monitor (whose file is attached once
    the run directory exists), its normalisation and observation history, with the evaluation
    env's kwargs checked. A problem is a :class:`agents.outputs.UsageError`."""
    base, inner, eval_plants = _batched_env(opts, run)
    monitor = VecMonitor(inner, None, info_keywords=MONITOR_INFO_KEYS)
    venv: VecEnv = monitor
    try:
        norm = normalization(run.hp.get("normalize"))
        if norm is not None:
            venv = VecNormalize(
                venv,
                gamma=float(run.hp.get("gamma", 0.99)),
                norm_obs=norm["norm_obs"],
                norm_reward=norm["norm_reward"],
            )
        vn = venv if isinstance(venv, VecNormalize) else None
        if run.history is not None:
            venv = run.history.wrap_outer(venv)  # the frame stack, over the normalisation
    except (ValueError, TypeError, AssertionError) as err:
        venv.close()
        raise _setup_error(err, f"invalid {opts.algo} hyperparameters") from None
    return Envs(base, monitor, venv, vn, eval_plants)


def _batched_env(
    opts: TrainOptions, run: RunConfig
) -> tuple[PendubotSB3VecEnv | RandomizedSB3VecEnv, VecEnv, list[PendubotParams] | None]:
    """The batched training env (randomised plants and references for a residual agent and
    with ``domain_randomization``), the same with the wrappers that go under the monitor (a
    residual agent's, an observation history's integral), and the held-out plants of a run
    on randomised plants (None for the others)."""
    hp, n_envs, train_kwargs = run.hp, run.n_envs, run.train_kwargs
    eval_plants: list[PendubotParams] | None = None
    try:
        # no per-step info (10-30x faster at 256 envs); the monitor's keys at episode ends
        base: PendubotSB3VecEnv | RandomizedSB3VecEnv
        inner: VecEnv
        if run.randomization is not None:
            dr = run.randomization
            base = inner = RandomizedSB3VecEnv(
                n_envs, full_info=False, episode_info=True, **dr.vec_env_kwargs(), **train_kwargs
            )
            plants = dr.plant_ranges()
            eval_plants = callbacks.eval_plants(dr.eval_plants, base.template.params, **plants)
        elif opts.residual is None:
            base = inner = PendubotSB3VecEnv(
                n_envs, full_info=False, episode_info=True, **train_kwargs
            )
        else:
            base = RandomizedSB3VecEnv(
                n_envs,
                n_groups=int(hp.get("n_groups", 8)),
                full_info=False,
                episode_info=True,
                **TRAIN_RANDOMIZATION,
                **train_kwargs,
            )
            inner = ResidualVecEnv(base, opts.residual, gate=hp.get("residual_gate"))
            eval_plants = residual_eval_plants(int(hp.get("eval_plants", 4)), base.template.params)
        if run.history is not None:
            inner = run.history.wrap_inner(inner)  # the integral, under the monitor
        eval_env = PendubotTrackEnv(**run.eval_kwargs)
        eval_env.close()
    except (ValueError, TypeError) as err:
        raise _setup_error(err, "env_kwargs") from None
    return base, inner, eval_plants


# ------------------------------------------------------------------------------ the model
def build_model(
    algo: str, hp: Mapping[str, Any], venv: VecEnv, seed: int, tb_dir: str | None
) -> BaseAlgorithm:
    """The SB3 model of ``algo`` on ``venv`` from resolved hyperparameters ``hp`` (what
    :func:`agents.rl.config.load_hyperparams` returns): schedules, the off-policy schedule per
    env count and the action noise built from their plain-data form
    (:func:`agents.rl.config.model_kwargs`)."""
    kwargs = model_kwargs(algo, hp, venv.num_envs)
    return ALGOS[algo](
        get_algo(algo).policy,
        venv,
        seed=seed,
        device="cpu",
        tensorboard_log=tb_dir,
        verbose=0,
        **kwargs,
    )


def make_model(
    opts: TrainOptions, run: RunConfig, envs: Envs, out: Path
) -> tuple[BaseAlgorithm, ResumeState | None]:
    """The third step of a run: the SB3 model on ``envs.venv`` (TensorBoard logs in
    ``out/tb`` with ``--tensorboard``); a residual agent's starts as the expert. With
    ``opts.resume`` and a checkpoint in ``out``, the checkpoint's model (weights, optimisers,
    step count, schedules, replay buffer; ``envs.vn`` gets its statistics) and the run's state
    there; otherwise the new model and None. A problem closes the envs and is a
    :class:`agents.outputs.UsageError`."""
    try:
        tb_dir = str(out / "tb") if opts.tensorboard else None
        model = build_model(opts.algo, run.hp, envs.venv, opts.seed, tb_dir)
        if opts.residual is not None:
            zero_init_residual(model)  # the untrained residual agent is the expert
    except (ValueError, TypeError, AssertionError) as err:
        envs.venv.close()
        raise _setup_error(err, f"invalid {opts.algo} hyperparameters") from None
    if not opts.resume:
        return model, None
    try:
        got = load_checkpoint(out, model, envs.vn)
    except (OSError, ValueError, KeyError, TypeError, EOFError, pickle.UnpicklingError) as err:
        envs.venv.close()
        raise UsageError(f"--out {out}: unreadable {CHECKPOINT_DIR}/: {err}") from None
    return (model, None) if got is None else got


def _eval_freq(opts: TrainOptions, run: RunConfig) -> int:
    """Env-steps between evaluations (a twentieth of the budget unless given), after a note on
    stderr if ``model.learn`` runs more env-steps than asked for (whole rollouts)."""
    effective = effective_timesteps(opts.algo, run.timesteps, run.n_envs, run.hp)
    if effective > run.timesteps > 0:
        print(
            f"pendubot train: note: {opts.algo} runs whole rollouts: {effective} env-steps "
            f"instead of {run.timesteps}",
            file=sys.stderr,
        )
    return opts.eval_freq or max(run.n_envs, effective // 20)


def _setup_error(err: BaseException, what: str) -> UsageError:
    return UsageError(f"{what}: {err}")


# ---------------------------------------------------------------------------- the run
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

    With ``opts.resume`` the run goes on from the checkpoint in ``opts.out``
    (:mod:`agents.rl.checkpoint`): the step count, the schedules, the expert env-steps, the
    wall time and the evaluation curve continue where they were; a complete run there is a
    :class:`agents.outputs.UsageError`. The resumed run holds the directory's lock as any run
    does; a lock left by a killed run is no obstacle (``flock`` ends with its process).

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
    if get_algo(opts.algo).backend == "sbx":
        _xla_threads(opts.threads)
    out_dir = OutputDir(
        opts.out,
        command="train",
        overwrite=opts.overwrite,
        argv=["train", *(argv or [])],
        resume=opts.resume,
    )
    if opts.resume:
        check_resumable(out_dir.path)
    run = resolve_config(opts)
    t0 = time.perf_counter()
    envs = make_envs(opts, run)
    model, resumed = make_model(opts, run, envs, out_dir.path)
    eval_freq = _eval_freq(opts, run)
    exp = _Experiment(opts, run, envs, model, out_dir, argv, t0, resumed)
    with out_dir:  # the lock; a resumed run: refused if another run wrote here meanwhile
        monitor_tmp = exp.open_monitor()
        try:
            interrupted = exp.pretrain_and_learn(eval_freq, on_eval, callbacks)
            final = exp.final_eval(interrupted)
            wall = time.perf_counter() - exp.t0
            model_path = exp.save_trained_model(monitor_tmp)
        except BaseException:
            exp.discard(monitor_tmp)
            raise
        result = exp.summarise(model_path, final, wall, interrupted)
        if interrupted:
            raise TrainingInterrupted(result)
        exp.drop_checkpoint()
    return result


class _Experiment:
    """A run of :func:`train` once its envs and model are built: the steps that write the run
    directory, and what they share (the expert env-steps so far, the evaluation callback, the
    checkpoint callback). A resumed run (``resumed``, the checkpoint's state) starts from the
    expert env-steps, the wall time and the evaluation curve saved there."""

    def __init__(
        self,
        opts: TrainOptions,
        run: RunConfig,
        envs: Envs,
        model: BaseAlgorithm,
        out_dir: OutputDir,
        argv: Sequence[str] | None,
        t0: float,
        resumed: ResumeState | None = None,
    ) -> None:
        self.opts, self.run, self.envs, self.model = opts, run, envs, model
        self.out_dir, self.out, self.argv = out_dir, out_dir.path, argv
        self.resumed = resumed
        # a resumed run's clock counts the training before the interruption too
        self.t0 = t0 if resumed is None else t0 - resumed.wall_time
        self.normalize_obs = envs.normalize_obs
        self.eval_policy = self._eval_policy()
        self.expert_steps = 0 if resumed is None else resumed.expert_env_steps
        self.bc_time = 0.0 if resumed is None else resumed.bc_wall_time
        self.cb: TrackingEvalCallback | None = None
        self.ckpt: ResumeCheckpoint | None = None
        #: the actor's weight average (``weight_average``), a resumed run's from its checkpoint
        self.average: WeightAverage | None = None
        if run.weights is not None:
            self.average = WeightAverage(run.weights)
            if resumed is not None:
                self.average.restore(resumed.arrays)

    @property
    def curve(self) -> list[dict[str, Any]]:
        """The evaluations so far (``eval_curve.json``)."""
        return self.cb.curve if self.cb is not None else []

    def save(self, path: Path) -> Path:
        """The model as it is now, with its metadata, at ``path`` (listed in the manifest)."""
        opts, model, vn = self.opts, self.model, self.envs.vn
        extra = {
            "method": opts.method_name,
            "seed": opts.seed,
            "rl_env_steps": int(model.num_timesteps),
            "expert_env_steps": self.expert_steps,
        }
        self.out_dir.register(path.name)
        return save_agent(
            model,
            path,
            algo=opts.algo,
            env_kwargs=self.run.train_kwargs,
            obs_rms=vn.obs_rms if vn is not None and vn.norm_obs else None,
            clip_obs=vn.clip_obs if vn is not None else 10.0,
            epsilon=vn.epsilon if vn is not None else 1e-8,
            extra=extra,
            env_id=opts.env_id,
            residual_bound=opts.residual,
            residual_gate=self.run.hp.get("residual_gate"),
            observation_history=self.run.history,
        )

    def _eval_policy(self) -> Callable[[BaseAlgorithm], Any] | None:
        """``model -> policy`` that the evaluations score: a residual agent over its expert, a
        model with its observation history; None: the model on raw observations."""
        opts, normalize_obs, history = self.opts, self.normalize_obs, self.run.history
        if opts.residual is not None:
            template = self.envs.base.template
            tau_max = float(template.tau_max)
            expert = ExpertBank(float(template.dt), tau_max).expert(template.exo.alpha)
            bound, gate = opts.residual, self.run.hp.get("residual_gate")

            def residual_agent(m: BaseAlgorithm) -> Any:
                return ResidualPolicy(RawObsPolicy(m, normalize_obs), bound, expert, tau_max, gate)

            return residual_agent
        if history is not None:
            alpha = float(self.envs.base.template.exo.alpha)  # the evaluation episodes'

            def with_history(m: BaseAlgorithm) -> Any:
                return RawObsPolicy(m, normalize_obs, history=history, alpha=alpha)

            return with_history
        return None

    def open_monitor(self) -> Path:
        """Attach the monitor to ``monitor.csv``, under a temporary name until the run ends
        (returned), and list the run's files and directories in the manifest."""
        monitor_tmp = self.out_dir.temp_path("monitor.csv")  # unique: never another run's
        self.out_dir.register("monitor.csv")
        monitor = self.envs.monitor
        monitor.results_writer = ResultsWriter(
            str(monitor_tmp),
            header={"t_start": monitor.t_start, "env_id": self.opts.env_id},
            extra_keys=MONITOR_INFO_KEYS,
        )
        if self.opts.tensorboard:
            self.out_dir.register("tb")
        return monitor_tmp

    def pretrain_and_learn(
        self,
        eval_freq: int,
        on_eval: Callable[[dict[str, Any]], bool] | None,
        extra: Sequence[BaseCallback] = (),
    ) -> bool:
        """The held-out starts, the expert's data (BC, DAgger, prefill), the callbacks (with
        ``extra``) and the learning; whether Ctrl-C stopped them (the run is then saved as it
        is, and checkpointed for ``--resume``)."""
        try:
            x0, w0 = eval_starts(self.opts.eval_episodes, self.run.eval_kwargs)
            data = self.pretrain(x0, w0)
            if self.resumed is None:
                self.bc_time = time.perf_counter() - self.t0
            self.cb = TrackingEvalCallback(
                x0=x0,
                w0=w0,
                env_kwargs=self.run.eval_kwargs,
                eval_freq=eval_freq,
                run_dir=self.out,
                save=self.save,
                normalize_obs=self.normalize_obs,
                step_offset=self.expert_steps,
                t0=self.t0,
                write_json=self.out_dir.write_json,
                on_eval=on_eval,
                log=_tqdm_line if self.opts.progress_bar else None,
                policy=self.eval_policy,
                plants=self.envs.eval_plants,
                weights=None if self.average is None else self.average.averaged,
            )
            if self.resumed is not None:
                self.cb.restore(self.resumed.curve, self.resumed.last_eval)
            self.learn(self.cb, data, eval_freq, extra)
        except (KeyboardInterrupt, SystemError) as exc:
            if not is_interrupt(exc):  # numba's SystemError of a Ctrl-C inside its kernel
                raise
            if self.ckpt is not None:
                self.ckpt.interrupted()
            return True
        return False

    def pretrain(self, x0: np.ndarray, w0: np.ndarray) -> Transitions | None:
        """``config.json`` and ``env_spec.json``, then the clone (``--bc``, DAgger rounds; the
        config again with its log) and the replay buffer's expert transitions (``--prefill``).
        Returns the expert's data (None: none)."""
        opts, run, vn = self.opts, self.run, self.envs.vn
        _write_config(self.out_dir, opts, run, self.argv, bc_logs=[], x0=x0, w0=w0)
        data = None
        if opts.bc:
            data, bc_logs = dagger(
                self.model,
                run.bc_cfg,
                seed=opts.seed,
                env_kwargs=run.train_kwargs,
                vec_normalize=vn,
                wrap=None if run.history is None else run.history.wrap_inner,
            )
            self.expert_steps += data.env_steps
            if vn is not None and run.bc_cfg.freeze_normalization:
                vn.training = False  # the clone's inputs and reward scale stay fixed
            _write_config(self.out_dir, opts, run, self.argv, bc_logs=bc_logs, x0=x0, w0=w0)
        if opts.prefill and self.resumed is None:  # a resumed buffer holds the expert's
            data = self.prefill(data)
        return data

    def prefill(self, data: Transitions | None) -> Transitions:
        """``--prefill`` expert transitions into the replay buffer: the clone's data, or new
        ones if it has fewer (returned)."""
        opts, bc_cfg, train_kwargs = self.opts, self.run.bc_cfg, self.run.train_kwargs
        assert isinstance(self.model, OffPolicyAlgorithm)
        if data is None or len(data) < opts.prefill:
            dt = float(train_kwargs.get("dt", 0.01))
            base = self.envs.base  # the nominal plant's limit (also under randomisation)
            nominal = base.template if isinstance(base, RandomizedSB3VecEnv) else base.batch
            tau_max = float(nominal.params.tau_max)
            expert = make_bc_expert(bc_cfg, dt=dt, tau_max=tau_max)
            steps = math.ceil(opts.prefill / bc_cfg.n_envs)
            data = collect_transitions(
                expert,
                n_envs=bc_cfg.n_envs,
                steps_per_env=steps,
                seed=opts.seed + 500_000,
                env_kwargs=train_kwargs,
                action_noise=bc_cfg.action_noise,
                wrap=None if self.run.history is None else self.run.history.wrap_inner,
            )
            self.expert_steps += data.env_steps
        prefill_replay_buffer(self.model, _head(data, opts.prefill))
        return data

    def checkpointer(self, every: int) -> ResumeCheckpoint:
        """The checkpoint callback (``checkpoint/``, listed in the manifest): every ``every``
        env-steps and at an interruption, with the run's state that :func:`train` resumes."""
        cb = self.cb
        assert cb is not None

        def state() -> dict[str, Any]:
            return {
                "expert_env_steps": self.expert_steps,
                "wall_time": time.perf_counter() - self.t0,
                "bc_wall_time": self.bc_time,
                **cb.resume_state(),
            }

        self.out_dir.register(CHECKPOINT_DIR)
        arrays = None if self.average is None else self.average.state
        return ResumeCheckpoint(self.out, every, state, self.envs.vn, arrays)

    def callbacks(
        self,
        cb: TrackingEvalCallback,
        data: Transitions | None,
        ckpt: ResumeCheckpoint,
        extra: Sequence[BaseCallback] = (),
    ) -> list[BaseCallback]:
        """The evaluation, the checkpoint, the caller's ``extra``, the exploration's or the
        entropy target's annealing, the tolerance curriculum, the actor's weight average, the
        fine-tuning of a clone (PPO) and the progress bar."""
        opts, bc_cfg = self.opts, self.run.bc_cfg
        callbacks: list[BaseCallback] = [cb, ckpt, *extra]
        if self.run.exploration is not None:
            callbacks.append(ExplorationAnneal(self.run.exploration))
        if self.run.entropy is not None:
            callbacks.append(EntropyAnneal(self.run.entropy))
        if self.run.tolerance is not None:
            callbacks.append(ToleranceCurriculum(self.run.tolerance))
        if self.average is not None:
            callbacks.append(self.average)
        if data is not None and opts.bc and _fine_tunes(opts.algo, bc_cfg):
            callbacks.append(
                CloneFineTuneCallback(
                    data,
                    self.normalize_obs,
                    critic_warmup_steps=bc_cfg.critic_warmup_steps,
                    bc_coef=bc_cfg.finetune_bc_coef,
                    anneal_steps=bc_cfg.finetune_bc_anneal_steps,
                    batch_size=bc_cfg.batch_size,
                    seed=opts.seed,
                )
            )
        if opts.progress_bar:
            callbacks.append(TqdmCallback())
        return callbacks

    def learn(
        self,
        cb: TrackingEvalCallback,
        data: Transitions | None,
        eval_freq: int,
        extra: Sequence[BaseCallback] = (),
    ) -> None:
        """``model.learn`` for the RL env-steps (a resumed run: those left, its step count and
        schedules going on), checkpointed every ``eval_freq`` env-steps; none (BC alone, or a
        resumed run with none left): the callback set up for the final evaluation."""
        model, resumed = self.model, self.resumed is not None
        remaining = self.run.timesteps - (int(model.num_timesteps) if resumed else 0)
        if self.run.timesteps > 0 and remaining > 0:
            self.ckpt = self.checkpointer(eval_freq)
            # Ctrl-C, SIGTERM: raised at a step's end, never inside the env's compiled kernels
            with SafePointInterrupt() as stop:
                callbacks = CallbackList(
                    [InterruptCallback(stop), *self.callbacks(cb, data, self.ckpt, extra)]
                )
                model.learn(
                    remaining,
                    callback=callbacks,
                    tb_log_name="run",
                    reset_num_timesteps=not resumed,
                )
        else:
            self.model.set_logger(Logger(folder=None, output_formats=[]))
            cb.init_callback(self.model)
            if self.average is not None:  # a resumed run with no step left: its average
                self.average.init_callback(self.model)
                self.average.on_training_end()

    def final_eval(self, interrupted: bool) -> dict[str, Any] | None:
        """A last evaluation of the model, unless Ctrl-C or ``on_eval`` stopped the run: then
        the latest one (None if none was made)."""
        cb = self.cb
        stopped = cb is not None and cb.stopped
        final = cb.evaluate() if cb is not None and not (interrupted or stopped) else None
        if final is None and self.curve:
            final = self.curve[-1]
        return final

    def save_trained_model(self, monitor_tmp: Path) -> Path:
        """``model.zip`` (returned), ``vecnormalize.pkl``, and ``monitor.csv`` closed and in
        place (a resumed run's after the episodes of the attempts before)."""
        model_path = self.save(self.out / "model.zip")
        vn = self.envs.vn
        if vn is not None:
            with self.out_dir.file("vecnormalize.pkl") as tmp:
                vn.save(str(tmp))
        self.envs.venv.close()  # closes the monitor file
        if self.resumed is not None:
            _continue_monitor(self.out / "monitor.csv", monitor_tmp)
        os.replace(monitor_tmp, self.out / "monitor.csv")
        return model_path

    def discard(self, monitor_tmp: Path) -> None:
        """After a failure: the envs closed and the temporary monitor file removed."""
        with contextlib.suppress(Exception):
            self.envs.venv.close()
        monitor_tmp.unlink(missing_ok=True)

    def drop_checkpoint(self) -> None:
        """A complete run needs no checkpoint (the replay buffer is large): removed, unlisted."""
        if CHECKPOINT_DIR in self.out_dir.files:
            remove_checkpoint(self.out)
            self.out_dir.unregister(CHECKPOINT_DIR)

    def summarise(
        self, model_path: Path, final: dict[str, Any] | None, wall: float, interrupted: bool
    ) -> TrainResult:
        """The run's result, written to ``summary.json``."""
        result = TrainResult(
            run_dir=self.out,
            model_path=model_path,
            rl_env_steps=int(self.model.num_timesteps),
            expert_env_steps=self.expert_steps,
            wall_time=wall,
            bc_wall_time=self.bc_time,
            final_eval=final or {},
            eval_curve=self.curve,
            interrupted=interrupted,
        )
        summary = {k: v for k, v in asdict(result).items() if k not in ("run_dir", "model_path")}
        summary["model_path"] = str(model_path)
        if self.average is not None:
            summary["weight_average"] = self.average.summary()
        self.out_dir.write_json("summary.json", summary, indent=1)
        return result


def _continue_monitor(previous: Path, tmp: Path) -> None:
    """Put the episodes of ``previous`` (the ``monitor.csv`` of the attempts before a resumed
    one) before those of ``tmp`` (the resumed run's), in ``tmp``: one file, one header, the
    times ``t`` of the new episodes counted from the first attempt's ``t_start``."""
    try:
        old = previous.read_text().splitlines(keepends=True)
        new = tmp.read_text().splitlines(keepends=True)
        shift = json.loads(new[0][1:])["t_start"] - json.loads(old[0][1:])["t_start"]
    except (OSError, ValueError, IndexError, KeyError, TypeError):
        return  # no previous monitor (or not one): the resumed run's alone
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=next(csv.reader(new[1:2])))
    for row in csv.DictReader(new[1:]):
        writer.writerow({**row, "t": round(float(row["t"]) + shift, 6)})
    tmp.write_text("".join(old) + buf.getvalue())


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


def _xla_threads(threads: int) -> None:
    """Limit XLA (an SBX run's JAX) to ``threads`` CPU threads, as ``torch.set_num_threads``
    does torch: through ``XLA_FLAGS``, which jax reads when it is first imported (a flag set
    already in the environment is kept; once jax is imported nothing changes)."""
    if "jax" in sys.modules:
        return
    flags = os.environ.get("XLA_FLAGS", "")
    more = []
    if "xla_cpu_multi_thread_eigen" not in flags and threads == 1:
        more.append("--xla_cpu_multi_thread_eigen=false")
    if "intra_op_parallelism_threads" not in flags:
        more.append(f"intra_op_parallelism_threads={int(threads)}")
    os.environ["XLA_FLAGS"] = " ".join([flags, *more]).strip()


def _write_config(
    out: OutputDir,
    opts: TrainOptions,
    run: RunConfig,
    argv: Sequence[str] | None,
    *,
    bc_logs: list[dict[str, float]],
    x0: np.ndarray,
    w0: np.ndarray,
) -> None:
    """``config.json`` (the options, the resolved hyperparameters and their sources, the BC
    settings and log, versions, the command line) and ``env_spec.json`` (the envs' kwargs and
    the evaluation starts)."""
    config = {
        "algo": opts.algo,
        "env_id": opts.env_id,
        "method": opts.method_name,
        "seed": opts.seed,
        "timesteps": run.timesteps,
        "n_envs": run.n_envs,
        "bc": opts.bc,
        "prefill": opts.prefill,
        "residual_bound": opts.residual,
        "hyperparams": dict(run.hp),
        "sources": dict(run.sources),
        # SAC/TD3: train_freq and gradient_steps per vector step, as SB3 got them, and the
        # gradient steps per transition they make (docs/rl.md)
        "vec_schedule": off_policy_schedule(opts.algo, run.hp, run.n_envs),
        "update_to_data": update_to_data(opts.algo, run.hp, run.n_envs),
        "bc_config": asdict(run.bc_cfg) if (opts.bc or opts.prefill) else None,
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
        "train_env_kwargs": env_kwargs_to_json(run.train_kwargs),
        "eval_env_kwargs": env_kwargs_to_json(run.eval_kwargs),
        "eval_seeds": [EVAL_SEED, EVAL_SEED + len(x0) - 1],
        "eval_x0": x0.tolist(),
        "eval_w0": w0.tolist(),
    }
    out.write_json("env_spec.json", spec, indent=1)
