"""``pendubot tune``: hyperparameter search with Optuna, on one machine or many.

::

    pendubot tune --algo ALGO --trials N [--storage URL] [--study NAME] [--timeout S]
                  [--env ID] [--timesteps N] [--n-envs K] [--evals K] [--eval-episodes E]
                  [--config FILE] [--pruner median|none] [--sampler-seed S] [--seed S]
                  [--out DIR] [--export FILE] [--quiet]

Each trial samples hyperparameters (:func:`sample_hyperparams`), trains with
:func:`agents.rl.train.train` on the batched :class:`agents.rl.vec_env.PendubotSB3VecEnv` into
``OUT/trial_NNNN`` (a complete run directory), and is scored by the held-out tracking
evaluation that ``pendubot train`` already runs (:class:`agents.rl.callbacks.TrackingEvalCallback`):
success rate first, then the median steady-state RMS error (:func:`trial_score`). Each
evaluation is reported to Optuna at its index (evaluation ``k`` comes after about
``k * timesteps / evals`` env-steps in every trial), and the pruner (Optuna's ``MedianPruner`` by
default) stops a trial whose evaluation curve falls below the median of the earlier trials'
at the same step; such a trial is recorded as pruned.

The study lives in an Optuna storage: by default a SQLite file ``OUT/study.db``; ``--storage``
takes any Optuna RDB URL (``postgresql://user:pass@host/db``, ``mysql+pymysql://...``) or
``journal:PATH`` (Optuna's journal file). The same command run on several machines against
one RDB URL and study name makes them workers of one study: Optuna's distributed mode
(docs/rl.md, "Tuning on several machines"). ``--trials`` counts this worker's trials.

``--export FILE`` writes the best trial as an RL Zoo YAML entry (the entry's defaults with the
tuned values and the trials' ``n_envs``, each value's source in its comment, and the command
that repeats the trial), which ``pendubot train --config FILE`` and
``python -m rl_zoo3.train --conf-file FILE`` both read. ``--trials 0 --export FILE`` exports
from an existing study without running a trial.

Why our own sampler rather than the Zoo's ``rl_zoo3.hyperparams_opt``: the Zoo's ranges are
for a handful of envs (``n_steps`` up to 2048 per env); here a rollout is ``n_steps`` times
256 batched envs, so ``n_steps`` and the minibatch count are sampled instead, and the Zoo
stays an optional extra.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna

from agents.algos import AlgoSpec, get_algo
from agents.outputs import UsageError, atomic_write_text
from agents.rl.checks import check_hyperparams, check_study, check_study_start
from agents.rl.config import TrainOptions, load_hyperparams
from agents.rl.train import TrainResult, train
from agents.zoo import entry_to_yaml
from pendubot_env import ENV_ID_V2, ENV_KWARGS
from pendubot_env.validation import check_int

__all__ = ["export_best", "open_study", "sample_hyperparams", "trial_score", "tune"]


def trial_score(record: Mapping[str, Any], eval_episodes: int) -> float:
    """One evaluation as one number to maximise: success rate, then steady-state RMS, then
    the return (the order in which ``pendubot train`` keeps its best model).

    ``success_rate - t / E`` with ``E`` evaluation episodes and a tie-break ``t`` in
    ``[0, 1)``: ``tanh(rms) / 2`` (below 1/2) while the median RMS is finite, else
    ``1/2 + 0.49 (1/2 - atan(mean_return / 1000) / pi)`` (from 1/2 to 0.99: a run whose
    evaluation episodes end before the steady-state window still ranks by how much return it
    collects). Success rates differ by at least ``1 / E``, so the order is lexicographic.
    """
    rms = float(record["rms_error_median"])
    if math.isfinite(rms):
        t = 0.5 * math.tanh(max(rms, 0.0))
    else:
        ret = float(record.get("mean_return", -math.inf))
        r = 0.5 + math.atan(ret / 1000.0) / math.pi if math.isfinite(ret) else 0.0
        t = 0.5 + 0.49 * (1.0 - r)
    return float(record["success_rate"]) - t / eval_episodes


# ----------------------------------------------------------------------------- sampling
def sample_hyperparams(
    trial: optuna.Trial | optuna.trial.FixedTrial,
    spec: AlgoSpec,
    base: Mapping[str, Any],
    n_envs: int,
) -> dict[str, Any]:
    """The hyperparameters trial ``trial`` tries: overrides of the entry ``base``.

    On-policy (PPO, RecurrentPPO): ``n_steps``, the number of minibatches per rollout (hence
    ``batch_size``), ``learning_rate``, ``gamma``, ``gae_lambda``, ``n_epochs``,
    ``clip_range``, ``ent_coef``, ``log_std_init`` and the width of the layers. Off-policy:
    ``learning_rate``, ``batch_size``, ``gamma``, ``tau`` (if the algorithm has one),
    ``train_freq`` (= ``gradient_steps``) and the width.
    """
    pk = dict(base.get("policy_kwargs") or {})
    out: dict[str, Any] = {
        "learning_rate": trial.suggest_float("learning_rate", 5e-5, 3e-3, log=True),
        "gamma": trial.suggest_categorical("gamma", [0.98, 0.99, 0.995]),
    }
    width = trial.suggest_categorical("width", [32, 64, 128])
    if not spec.replay_buffer:
        n_steps = trial.suggest_categorical("n_steps", [32, 64, 128])
        minibatches = trial.suggest_categorical("minibatches", [2, 4, 8])
        out.update(
            n_steps=n_steps,
            batch_size=max(1, n_steps * n_envs // minibatches),
            gae_lambda=trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98]),
            n_epochs=trial.suggest_categorical("n_epochs", [5, 10, 20]),
            clip_range=trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
            ent_coef=trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
        )
        pk["log_std_init"] = trial.suggest_float("log_std_init", -2.5, 0.0)
        depth = 1 if spec.actor == "recurrent" else 2
        pk["net_arch"] = {"pi": [width] * depth, "vf": [width] * depth}
    else:
        freq = trial.suggest_categorical("train_freq", [1, 4, 8, 16])
        out.update(
            batch_size=trial.suggest_categorical("batch_size", [64, 128, 256, 512]),
            train_freq=freq,
            gradient_steps=freq,
        )
        if "tau" in base or spec.name.removeprefix("sbx_") in ("sac", "td3", "tqc"):
            out["tau"] = trial.suggest_categorical("tau", [0.005, 0.01, 0.02])
        pk["net_arch"] = [width, width]
    out["policy_kwargs"] = pk
    return out


# ------------------------------------------------------------------------------ storage
def _storage(url: str, out: Path) -> Any:
    """An Optuna storage for ``url``, connected now: a bad URL is a one-line ``UsageError``."""
    try:
        if url.startswith("journal:"):
            from optuna.storages import JournalStorage
            from optuna.storages.journal import JournalFileBackend

            path = Path(url[len("journal:") :].removeprefix("//"))
            path.parent.mkdir(parents=True, exist_ok=True)
            return JournalStorage(JournalFileBackend(str(path)))
        kwargs: dict[str, Any] = {}
        if url.startswith("sqlite:"):
            # several local workers share one file: wait for its lock instead of failing
            kwargs = {"connect_args": {"timeout": 120}}
            target = url.split(":///", 1)[1] if ":///" in url else ""
            if target and target != ":memory:":
                Path(target).parent.mkdir(parents=True, exist_ok=True)
        return _rdb_storage(url, kwargs)
    except Exception as err:  # SQLAlchemy/driver/OS errors: all mean "this storage won't do"
        first = (str(err).strip().splitlines() or [type(err).__name__])[0]
        raise UsageError(f"cannot open storage {url!r}: {type(err).__name__}: {first}") from None


#: Errors of workers that create the storage's tables at the same moment (SQLite,
#: PostgreSQL): the loser retries and finds the tables made.
_RACES = ("already exists", "duplicate key", "database is locked", "unique constraint")


def _rdb_storage(url: str, engine_kwargs: dict[str, Any]) -> Any:
    for attempt in range(10):
        try:
            return optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs)
        except Exception as err:
            if attempt == 9 or not any(r in str(err).lower() for r in _RACES):
                raise
            time.sleep(0.2 * (attempt + 1))
    raise AssertionError("unreachable")  # pragma: no cover


def open_study(
    storage: str,
    study: str,
    out: Path,
    *,
    pruner: optuna.pruners.BasePruner | None = None,
    sampler_seed: int | None = None,
    trials: int | None = None,
) -> optuna.Study:
    """Create or join the study ``study`` in ``storage`` (maximised; TPE sampler), once
    :func:`agents.rl.checks.check_study` accepts it (``trials``: this worker's)."""
    opened = _storage(storage, out)
    check_study(opened, study, out, 1 if trials is None else trials)
    return optuna.create_study(
        storage=opened,
        study_name=study,
        direction="maximize",
        load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=sampler_seed),
        pruner=pruner if pruner is not None else optuna.pruners.NopPruner(),
    )


def _pruner(name: str) -> optuna.pruners.BasePruner:
    if name == "median":
        # two complete trials before pruning; never at the first evaluation (an untrained
        # policy's score says nothing)
        return optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=1)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise ValueError(f"pruner must be 'median' or 'none', got {name!r}")


# ---------------------------------------------------------------------------- tuning
def tune(
    algo: str,
    *,
    trials: int,
    out: Path,
    storage: str | None = None,
    study: str | None = None,
    timeout: float | None = None,
    env_id: str = ENV_ID_V2,
    timesteps: int | None = None,
    n_envs: int | None = None,
    evals: int = 5,
    eval_episodes: int = 8,
    config: Mapping[str, Any] | None = None,
    pruner: optuna.pruners.BasePruner | str = "median",
    sampler_seed: int | None = None,
    seed: int = 0,
    quiet: bool = False,
) -> optuna.Study:
    """Run ``trials`` trials (this worker's) of the study; see the module docstring.

    Everything is checked, and the storage opened, before the first trial. Returns the study.
    """
    spec = get_algo(algo)
    if env_id not in ENV_KWARGS:
        raise ValueError(f"env_id must be one of {sorted(ENV_KWARGS)}, got {env_id!r}")
    check_int(trials, "trials", minimum=0)
    check_int(evals, "evals")
    check_int(eval_episodes, "eval_episodes")
    if timeout is not None and not timeout > 0:
        raise ValueError(f"timeout must be > 0 seconds, got {timeout!r}")
    base, _ = load_hyperparams(spec.name, dict(config or {}), env_id)
    check_hyperparams(spec.name, base, n_envs=n_envs, timesteps=timesteps)
    envs = int(n_envs or base.get("n_envs", 1))
    budget = int(timesteps if timesteps is not None else max(1, int(base["n_timesteps"]) // 3))
    check_int(budget, "timesteps")
    pr = _pruner(pruner) if isinstance(pruner, str) else pruner
    out = Path(out)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    url = storage or f"sqlite:///{(out / 'study.db').as_posix()}"
    name = f"pendubot-{spec.name}-{env_id}" if study is None else study
    check_study_start(url, name, trials)  # nothing is written before these checks
    st = open_study(url, name, out, pruner=pr, sampler_seed=sampler_seed, trials=trials)
    st.set_user_attr("algo", spec.name)
    st.set_user_attr("env_id", env_id)
    objective = _Objective(
        spec=spec,
        base=base,
        config=dict(config or {}),
        out=out,
        env_id=env_id,
        budget=budget,
        n_envs=envs,
        evals=evals,
        eval_episodes=eval_episodes,
        seed=seed,
        quiet=quiet,
    )
    if trials:
        st.optimize(objective, n_trials=trials, timeout=timeout, catch=())
    return st


@dataclass(frozen=True)
class _Objective:
    """One trial of :func:`tune`: sample, train, record, score (Optuna's objective)."""

    spec: AlgoSpec
    base: Mapping[str, Any]
    config: Mapping[str, Any]
    out: Path
    env_id: str
    budget: int
    n_envs: int
    evals: int
    eval_episodes: int
    seed: int
    quiet: bool

    def __call__(self, trial: optuna.Trial) -> float:
        opts = self.options(trial)
        res, pruned = self.run_trial(trial, opts)
        best = max(res.eval_curve, key=lambda r: trial_score(r, self.eval_episodes))
        self.record(trial, res, best, opts)
        if not self.quiet:
            self.report(trial, res, best, pruned)
        if pruned:
            raise optuna.TrialPruned()
        # the best evaluation of the curve (the first, untrained one included): the one
        # that the trial's best_model.zip holds
        return trial_score(best, self.eval_episodes)

    def options(self, trial: optuna.Trial) -> TrainOptions:
        """The trial's run: its sampled hyperparameters over ``--config``, in
        ``OUT/trial_NNNN``."""
        spec, envs, budget = self.spec, self.n_envs, self.budget
        sampled = sample_hyperparams(trial, spec, self.base, envs)
        cfg = {**self.config, **sampled}
        return TrainOptions(
            algo=spec.name,
            out=self.out / f"trial_{trial.number:04d}",
            env_id=self.env_id,
            timesteps=budget,
            seed=self.seed,
            n_envs=envs,
            config=cfg,
            eval_freq=max(envs, budget // self.evals),
            eval_episodes=self.eval_episodes,
            progress_bar=False,
            method=f"tune:{spec.name}",
        )

    def run_trial(self, trial: optuna.Trial, opts: TrainOptions) -> tuple[TrainResult, bool]:
        """Train the trial's run, each evaluation reported to Optuna; the result, and whether
        the pruner stopped it."""
        pruned = False
        scores: list[float] = []

        def on_eval(rec: dict[str, Any]) -> bool:
            nonlocal pruned
            s = trial_score(rec, self.eval_episodes)
            scores.append(s)
            # the step is the evaluation's index (1, 2, ...), the same env-steps in every
            # trial up to a rollout: Optuna's pruners compare trials at equal steps, and
            # env-steps differ with each trial's n_steps
            trial.report(s, len(scores))
            pruned = trial.should_prune()
            return not pruned

        res = train(opts, on_eval=on_eval)
        return res, pruned

    def record(
        self, trial: optuna.Trial, res: TrainResult, best: Mapping[str, Any], opts: TrainOptions
    ) -> None:
        """The trial's hyperparameters (with the ``n_envs`` it trained on), run, training
        options and best evaluation, as its user attributes."""
        config = json.loads((res.run_dir / "config.json").read_text())
        # config.json's hyperparams keep the entry's n_envs; the run's (--n-envs) is the one
        # the trial trained on, and the one its batch_size and rollout were sampled for
        hp = {**config["hyperparams"], "n_envs": int(config["n_envs"])}
        trial.set_user_attr("hyperparams", hp)
        trial.set_user_attr(
            "train_options",
            {
                "n_envs": int(config["n_envs"]),
                "timesteps": opts.timesteps,
                "seed": opts.seed,
                "eval_freq": opts.eval_freq,
                "eval_episodes": opts.eval_episodes,
            },
        )
        trial.set_user_attr("run_dir", str(res.run_dir))
        trial.set_user_attr("rl_env_steps", res.rl_env_steps)
        trial.set_user_attr("wall_time", res.wall_time)
        trial.set_user_attr(
            "best_eval",
            {
                k: best[k]
                for k in (
                    "env_steps",
                    "success_rate",
                    "rms_error_median",
                    "terminated_rate",
                    "mean_return",
                )
            },
        )

    def report(
        self, trial: optuna.Trial, res: TrainResult, best: Mapping[str, Any], pruned: bool
    ) -> None:
        """One line on stderr for the trial."""
        steps_s = res.rl_env_steps / max(res.wall_time, 1e-9)
        state = "pruned" if pruned else "done"
        score = trial_score(best, self.eval_episodes)
        print(
            f"trial {trial.number}: {state} after {res.rl_env_steps} env-steps "
            f"({steps_s:.0f} env-steps/s); best eval success {best['success_rate']:.2f}, "
            f"RMS {best['rms_error_median']:.3g} rad (score {score:.4f})",
            file=sys.stderr,
            flush=True,
        )


def _trained_envs(trial: optuna.trial.FrozenTrial) -> int | None:
    """The envs ``trial`` trained on: recorded with it (its ``train_options``), else (a study
    made by an earlier version, whose ``hyperparams`` hold the entry's ``n_envs``) its run
    directory's ``config.json`` if it is on this machine, else None."""
    recorded = trial.user_attrs.get("train_options")
    if recorded is not None:
        return int(recorded["n_envs"])
    try:
        config = Path(trial.user_attrs["run_dir"]) / "config.json"
        return int(json.loads(config.read_text())["n_envs"])
    except (KeyError, OSError, ValueError, TypeError):
        return None


def _export_notes(
    trial: optuna.trial.FrozenTrial, algo: str, env_id: str, n_envs: int | None
) -> list[str]:
    """The header lines of :func:`export_best` on what the entry does not reproduce: the
    trial's budget, seed and evaluations (options of ``pendubot train``, not
    hyperparameters), ``n_envs`` where it is unknown, the Zoo's off-policy schedule."""
    notes = []
    opts = trial.user_attrs.get("train_options")
    if opts is not None:
        notes.append(
            f"The trial trained {trial.user_attrs.get('rl_env_steps')} env-steps (pendubot "
            "train's --timesteps, not n_timesteps below). To repeat it:\n"
            f"pendubot train --algo {algo} --env {env_id} --config THIS --timesteps "
            f"{opts['timesteps']} --seed {opts['seed']} --eval-freq {opts['eval_freq']} "
            f"--eval-episodes {opts['eval_episodes']}"
        )
    if n_envs is None:
        notes.append(
            "n_envs below is the entry's, maybe not the trial's: the study (made by an earlier "
            "pendubot tune)\ndid not record the envs its trials trained on, and the trial's "
            "run directory is not here;\nbatch_size was sampled for the trial's n_envs."
        )
    elif get_algo(algo).replay_buffer and n_envs > 1:
        notes.append(
            "The Zoo counts train_freq and gradient_steps in vector steps of n_envs "
            "transitions, pendubot train\nin env-steps: under the Zoo this entry makes "
            f"about {n_envs} times fewer gradient steps per transition than the trial."
        )
    return notes


def export_best(study: optuna.Study, path: Path, *, algo: str, env_id: str) -> Path:
    """Write the study's best trial as an RL Zoo YAML entry for ``env_id`` (atomically).

    The entry is the file's defaults with the trial's values, ``n_envs`` the one the trials
    trained on (``--n-envs``; what the sampled ``batch_size`` is for); each tuned value's
    comment names the study and trial, the others keep their source. The header says how to
    repeat the trial (its budget, seed and evaluations are options of ``pendubot train``,
    not hyperparameters) and what the entry cannot reproduce: the trial's ``n_envs`` if the
    study did not record it (a study from before it did, whose run directory is not here),
    an off-policy schedule under the Zoo with ``n_envs`` > 1.
    """
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        raise UsageError(f"study {study.study_name!r} has no complete trial to export")
    best = study.best_trial
    hp = dict(best.user_attrs["hyperparams"])
    default, sources = load_hyperparams(algo, None, env_id)
    n_envs = _trained_envs(best)
    if n_envs is not None:  # the trial's, not the entry's (--n-envs)
        hp["n_envs"] = n_envs
    # the keys the sampler set (also where a sampled value equals the default's), replayed
    # from the trial's parameters
    fixed = optuna.trial.FixedTrial(best.params)
    tuned = set(sample_hyperparams(fixed, get_algo(algo), default, int(hp.get("n_envs", 1))))
    steps = best.user_attrs.get("rl_env_steps")
    tag = (
        f"ours: pendubot tune, study {study.study_name}, trial {best.number} "
        f"(score {best.value:.4f}, {steps} env-steps)"
    )
    out_sources = {
        k: tag if k in tuned or default.get(k) != v else sources.get(k, "") for k, v in hp.items()
    }
    if n_envs is not None and default.get("n_envs") != n_envs:
        out_sources["n_envs"] = (
            f"ours: the envs the trials of study {study.study_name} trained on (tune's "
            "--n-envs or --config; a sampled batch_size is for them)"
        )
    zoo = f"python -m rl_zoo3.train --algo {algo}"
    if get_algo(algo).backend == "sbx":  # SBX's train_sbx.py puts its classes under SB3's names
        zoo = f"the Zoo under SBX (its train_sbx.py) --algo {algo.removeprefix('sbx_')}"
    header = (
        f"{algo} for {env_id}: the best trial of pendubot tune study {study.study_name!r}\n"
        f"(trial {best.number} of {len(study.trials)}). RL Zoo YAML: pendubot train --algo "
        f"{algo} --config THIS\nand {zoo} --conf-file THIS both read it."
    )
    header = "\n".join([header, *_export_notes(best, algo, env_id, n_envs)])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(path, entry_to_yaml(env_id, hp, out_sources, header=header))
