"""The configuration of ``pendubot train``: its options, its hyperparameters and their SB3 form.

:class:`TrainOptions` holds the command-line options, validated. The hyperparameters are
data: :func:`load_hyperparams` reads the env id's RL Zoo YAML entry of
``agents/hyperparams/ALGO.yml`` with the overrides of a ``--config`` file
(:func:`read_config`), and :func:`load_bc_config` the behaviour-cloning settings of
``bc.yml``. :func:`resolve_config` is the first step of a run (:func:`agents.rl.train.train`):
all of these, checked and adjusted to the options, as one :class:`RunConfig`.
:func:`model_kwargs` turns resolved hyperparameters into the SB3 constructor's keywords
(the RL Zoo's ``ExperimentManager._preprocess_hyperparams``): schedules, the off-policy
schedule per env count (:func:`vec_train_schedule`) and the action noise.
"""

from __future__ import annotations

import importlib.util
import inspect
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import LinearSchedule

from agents.algos import get_algo
from agents.outputs import UsageError
from agents.policies.obs_history import FREQUENCY_WRAPPER, ObservationHistory
from agents.policies.residual import check_bound
from agents.policies.sb3_models import ALGOS, policy_kwargs_from_json
from agents.rl.callbacks import EVAL_SEED
from agents.rl.checks import check_hyperparams
from agents.rl.curriculum import ToleranceSchedule
from agents.rl.exploration import EntropySchedule, ExplorationSchedule
from agents.rl.imitation import BCConfig
from agents.rl.randomized_vec_env import TrainingRandomization
from agents.rl.weight_average import WeightAverageSchedule
from agents.zoo import parse_entry, read_hyperparams_file
from pendubot_env import ENV_ID_V2, ENV_KWARGS
from pendubot_env.params import PendubotParams
from pendubot_env.validation import check_int, check_positive

__all__ = [
    "HYPERPARAMS_DIR",
    "RunConfig",
    "TrainOptions",
    "effective_timesteps",
    "load_bc_config",
    "load_hyperparams",
    "model_kwargs",
    "normalization",
    "off_policy_schedule",
    "randomization",
    "read_config",
    "resolve_config",
    "update_to_data",
    "vec_train_schedule",
]

HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"


#: Hyperparameter keys that are ours (RL-Zoo conventions), not SB3 constructor arguments.
_META_KEYS = frozenset(
    {
        "n_timesteps",
        "n_envs",
        "policy",
        "normalize",
        "env_kwargs",
        "noise_type",
        "noise_std",
        "n_groups",
        "eval_plants",
        "residual_gate",
        "frame_stack",
        "env_wrapper",
        "domain_randomization",
        "exploration_anneal",
        "entropy_anneal",
        "weight_average",
        "tolerance_curriculum",
    }
)


# ---------------------------------------------------------------------------- hyperparameters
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

    Returns the hyperparameters (``policy_kwargs`` and ``normalize`` as data; a
    ``domain_randomization`` as the full mapping it resolves to,
    :class:`agents.rl.randomized_vec_env.TrainingRandomization`) and, per key, where its value
    comes from: the comment on its line, or "--config" for an override.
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
    if "domain_randomization" in hp:
        dr = TrainingRandomization.from_hyperparam(hp["domain_randomization"])
        hp["domain_randomization"] = False if dr is None else dr.to_hyperparam()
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
            kind = "a JAX actor (BC trains torch actors)" if spec.backend == "sbx" else None
            raise ValueError(
                f"--bc does not support {spec.name} ({kind or f'a {spec.actor} actor'})"
            )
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


def _check_resume_options(opts: TrainOptions) -> None:
    """``resume`` continues a run as it is: not with ``overwrite``, not with ``bc`` (the
    clone's data is not in the checkpoint)."""
    if opts.resume and opts.overwrite:
        raise ValueError("resume and overwrite exclude each other (--resume, --overwrite)")
    if opts.resume and opts.bc:
        raise ValueError("resume does not support bc (the clone's data is not checkpointed)")


# ------------------------------------------------------------------------------ the run's
@dataclass(frozen=True)
class RunConfig:
    """What a run resolves from its :class:`TrainOptions` before it builds anything
    (:func:`resolve_config`; ``config.json`` and ``env_spec.json`` record it).

    Attributes
    ----------
    hp, sources : dict
        The hyperparameters and, per key, where its value comes from (as
        :func:`load_hyperparams` returns them), with the run's own adjustments: a clone's
        fine-tuning learning rate, an expert-prefilled run's ``learning_starts``.
    bc_cfg : BCConfig
        ``bc.yml`` with the ``--config`` file's ``bc`` overrides and ``--dagger``.
    n_envs : int
        Training envs.
    timesteps : int
        RL env-steps asked for (:func:`effective_timesteps` says how many run).
    train_kwargs, eval_kwargs : dict
        The kwargs of the training and of the evaluation env.
    history : ObservationHistory or None
        The observation history of the hyperparameters (``frame_stack``, ``env_wrapper``).
    randomization : TrainingRandomization or None
        The hyperparameters' ``domain_randomization`` (None: off, the nominal plant and
        reference).
    exploration : ExplorationSchedule or None
        The hyperparameters' ``exploration_anneal`` (:mod:`agents.rl.exploration`; None: off).
    entropy : EntropySchedule or None
        The hyperparameters' ``entropy_anneal`` (:mod:`agents.rl.exploration`; None: off).
    weights : WeightAverageSchedule or None
        The hyperparameters' ``weight_average`` (:mod:`agents.rl.weight_average`; None: off).
    tolerance : ToleranceSchedule or None
        The hyperparameters' ``tolerance_curriculum`` (:mod:`agents.rl.curriculum`; None:
        off).
    """

    hp: dict[str, Any]
    sources: dict[str, str]
    bc_cfg: BCConfig
    n_envs: int
    timesteps: int
    train_kwargs: dict[str, Any]
    eval_kwargs: dict[str, Any]
    history: ObservationHistory | None
    randomization: TrainingRandomization | None = None
    exploration: ExplorationSchedule | None = None
    entropy: EntropySchedule | None = None
    weights: WeightAverageSchedule | None = None
    tolerance: ToleranceSchedule | None = None


def resolve_config(opts: TrainOptions) -> RunConfig:
    """The first step of a run: the hyperparameters, BC settings, env kwargs and observation
    history of ``opts``, checked. A problem is a :class:`agents.outputs.UsageError`."""
    cfg = dict(opts.config)
    bc_over = cfg.pop("bc", None) or {}
    try:
        hp, sources = load_hyperparams(
            opts.algo, cfg, opts.env_id, residual=opts.residual is not None
        )
        check_hyperparams(opts.algo, hp, n_envs=opts.n_envs, timesteps=opts.timesteps)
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
    tau_max = float(train_kwargs.get("tau_max") or PendubotParams().tau_max)
    history = _observation_history(opts, hp, float(train_kwargs.get("dt", 0.01)), tau_max)
    if opts.prefill and "learning_starts" not in cfg:
        hp["learning_starts"] = 0
        sources["learning_starts"] = "ours: expert-prefilled runs learn from the first step"
    dr = _randomization(opts, hp, n_envs)
    if history is not None and history.frequency and (dr is None or not isinstance(dr.alpha, list)):
        raise UsageError(
            f"env_wrapper {FREQUENCY_WRAPPER} needs domain_randomization with an alpha range: "
            "with one alpha the appended value is a constant, which tells the policy nothing"
        )
    exploration = _exploration(opts, hp)
    entropy = _entropy(opts, hp)
    weights = _weights(opts, hp)
    tolerance = _tolerance(hp)
    return RunConfig(hp, sources, bc_cfg, n_envs, timesteps, train_kwargs, eval_kwargs, history, dr,
                     exploration, entropy, weights, tolerance)  # fmt: skip


def _exploration(opts: TrainOptions, hp: Mapping[str, Any]) -> ExplorationSchedule | None:
    """The hyperparameters' ``exploration_anneal``, checked, and only for PPO's
    state-independent Gaussian noise."""
    try:
        schedule = ExplorationSchedule.from_hyperparam(hp.get("exploration_anneal"))
    except (ValueError, TypeError) as err:
        raise UsageError(str(err)) from None
    if schedule is not None and (opts.algo != "ppo" or hp.get("use_sde")):
        raise UsageError(
            "exploration_anneal is for ppo without use_sde (its policy's learned log_std), "
            f"not {opts.algo}" + (" with use_sde" if hp.get("use_sde") else "")
        )
    return schedule


def normalization(value: Any) -> dict[str, bool] | None:
    """The ``VecNormalize`` switches of a ``normalize`` hyperparameter: ``{norm_obs,
    norm_reward}``, each True unless the mapping says otherwise, or None (no normalisation:
    False, None, or both switches off).

    Raises
    ------
    ValueError
        Neither a bool nor a mapping of those two keys.
    """
    if value is False or value is None:
        return None
    if value is True:
        return {"norm_obs": True, "norm_reward": True}
    if isinstance(value, dict) and set(value) <= {"norm_obs", "norm_reward"}:
        out = {
            "norm_obs": bool(value.get("norm_obs", True)),
            "norm_reward": bool(value.get("norm_reward", True)),
        }
        return out if any(out.values()) else None
    raise ValueError(f"normalize must be a bool or {{norm_obs, norm_reward}}, got {value!r}")


def _weights(opts: TrainOptions, hp: Mapping[str, Any]) -> WeightAverageSchedule | None:
    """The hyperparameters' ``weight_average``, checked, and only for a learner with a separate
    actor (the off-policy ones)."""
    try:
        schedule = WeightAverageSchedule.from_hyperparam(hp.get("weight_average"))
    except (ValueError, TypeError) as err:
        raise UsageError(str(err)) from None
    if schedule is not None and not get_algo(opts.algo).replay_buffer:
        raise UsageError(
            "weight_average is for the learners with a separate actor (sac, td3, tqc, crossq "
            f"and their sbx_ forms), not {opts.algo}"
        )
    if schedule is None or not schedule.freeze_normalization:
        return schedule
    norm = hp.get("normalize")
    try:
        normalised = normalization(norm) is not None
    except ValueError as err:
        raise UsageError(str(err)) from None
    if not normalised:
        raise UsageError(
            "weight_average.freeze_normalization needs a normalised run (normalize), "
            f"got normalize {norm!r}"
        )
    return schedule


def _tolerance(hp: Mapping[str, Any]) -> ToleranceSchedule | None:
    """The hyperparameters' ``tolerance_curriculum``, checked (any learner)."""
    try:
        return ToleranceSchedule.from_hyperparam(hp.get("tolerance_curriculum"))
    except (ValueError, TypeError) as err:
        raise UsageError(str(err)) from None


def _entropy(opts: TrainOptions, hp: Mapping[str, Any]) -> EntropySchedule | None:
    """The hyperparameters' ``entropy_anneal``, checked, and only for a maximum-entropy
    learner (a squashed Gaussian actor) whose temperature is learned (``ent_coef: auto``)."""
    try:
        schedule = EntropySchedule.from_hyperparam(hp.get("entropy_anneal"))
    except (ValueError, TypeError) as err:
        raise UsageError(str(err)) from None
    if schedule is None:
        return None
    if get_algo(opts.algo).actor != "squashed":
        raise UsageError(
            f"entropy_anneal is for sac, tqc and crossq (a learned temperature), not {opts.algo}"
        )
    ent_coef = hp.get("ent_coef", "auto")
    if not (isinstance(ent_coef, str) and ent_coef.startswith("auto")):
        raise UsageError(
            "entropy_anneal needs a learned temperature (ent_coef: auto), got ent_coef "
            f"{ent_coef!r}"
        )
    return schedule


def _randomization(
    opts: TrainOptions, hp: Mapping[str, Any], n_envs: int
) -> TrainingRandomization | None:
    """The hyperparameters' ``domain_randomization`` (:func:`randomization`), and not with an
    option it cannot go with."""
    if hp.get("domain_randomization") and opts.residual is not None:
        raise UsageError(
            "domain_randomization cannot be combined with --residual (a residual agent trains "
            "on randomised plants already: residual_ALGO.yml's n_groups and eval_plants)"
        )
    try:
        return randomization(hp, n_envs)
    except (ValueError, TypeError) as err:
        raise UsageError(str(err)) from None


def randomization(hp: Mapping[str, Any], n_envs: int | None = None) -> TrainingRandomization | None:
    """The ``domain_randomization`` of resolved hyperparameters ``hp`` (None: off), checked
    against the run's ``n_envs`` (default: the hyperparameters'), whose multiple its
    ``groups`` must be. ``ValueError``/``TypeError`` otherwise."""
    dr = TrainingRandomization.from_hyperparam(hp.get("domain_randomization"))
    envs = int(hp.get("n_envs", 1) if n_envs is None else n_envs)
    if dr is not None and envs % dr.groups:
        raise ValueError(f"domain_randomization.groups ({dr.groups}) must divide n_envs ({envs})")
    return dr


def _observation_history(
    opts: TrainOptions, hp: Mapping[str, Any], dt: float, tau_max: float
) -> ObservationHistory | None:
    """The hyperparameters' observation history, if any, and not with an option it cannot go
    with."""
    try:
        history = ObservationHistory.from_hyperparams(hp, dt, tau_max)
    except (ValueError, TypeError) as err:
        raise UsageError(f"observation history: {err}") from None
    if history is not None:
        # the residual's inputs and an LSTM's state are the env's six observations: a history
        # on top of them is not built; the expert's data (--bc, --dagger, --prefill) are
        # collected through the env_wrapper's wrappers, but not stacked
        other = [
            flag
            for flag, on in (
                ("--residual", opts.residual is not None),
                (f"--algo {opts.algo}", get_algo(opts.algo).actor == "recurrent"),
            )
            if on
        ]
        if other:
            raise UsageError(f"frame_stack/env_wrapper cannot be combined with {other[0]}")
        expert_data = [
            flag
            for flag, on in (
                ("--bc", opts.bc),
                ("--dagger", opts.dagger is not None),
                ("--prefill", bool(opts.prefill)),
            )
            if on
        ]
        if expert_data and history.frame_stack > 1:
            raise UsageError(f"frame_stack cannot be combined with {expert_data[0]}")
    return history


# ------------------------------------------------------------------------------ SB3's form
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


def off_policy_schedule(algo: str, hp: Mapping[str, Any], n_envs: int) -> dict[str, Any]:
    """Off-policy: the ``train_freq`` and ``gradient_steps`` SB3 gets (empty on-policy)."""
    if not get_algo(algo).replay_buffer:
        return {}
    sig = inspect.signature(ALGOS[algo].__init__).parameters
    tf = hp.get("train_freq", sig["train_freq"].default)
    gs = hp.get("gradient_steps", sig["gradient_steps"].default)
    f, g = vec_train_schedule(tf, gs, n_envs)
    return {"train_freq": list(f) if isinstance(f, tuple) else f, "gradient_steps": g}


def update_to_data(algo: str, hp: Mapping[str, Any], n_envs: int) -> float | None:
    """The update-to-data ratio of an off-policy run: gradient steps per collected transition.

    With the schedule SB3 gets (:func:`off_policy_schedule`: ``train_freq`` ``f'`` vector steps,
    ``gradient_steps`` ``g'`` per update) on ``n_envs`` envs, ``g' / (f' n_envs)``; in the
    hyperparameter file's own terms (both counted in env-steps) ``gradient_steps /
    train_freq`` up to the rounding. ``gradient_steps = -1`` (as many as collected) is 1.
    None on-policy and for a ``[n, "episode"]`` frequency (it depends on the episodes' length).

    Examples
    --------
    >>> hp = {"train_freq": 16, "gradient_steps": 4}
    >>> update_to_data("sac", hp, 1), update_to_data("sac", hp, 16), update_to_data("ppo", hp, 1)
    (0.25, 0.25, None)
    """
    sched = off_policy_schedule(algo, hp, n_envs)
    if not sched:
        return None
    freq, grad = sched["train_freq"], sched["gradient_steps"]
    if isinstance(freq, list | tuple):
        if freq[1] == "episode":
            return None
        freq = freq[0]
    return 1.0 if grad == -1 else float(grad) / (int(freq) * n_envs)


def model_kwargs(algo: str, hp: Mapping[str, Any], n_envs: int) -> dict[str, Any]:
    """The SB3 constructor's keywords (but the policy, env, seed and logging) of ``algo`` from
    resolved hyperparameters ``hp`` (what :func:`load_hyperparams` returns), for ``n_envs``
    envs: the schedules, the off-policy schedule per env count and the action noise built
    from their plain-data form."""
    kwargs = {k: v for k, v in hp.items() if k not in _META_KEYS}
    kwargs.update(off_policy_schedule(algo, hp, n_envs))
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = _schedule(kwargs["learning_rate"], "learning_rate")
    if "clip_range" in kwargs:
        kwargs["clip_range"] = _schedule(kwargs["clip_range"], "clip_range")
    if isinstance(kwargs.get("train_freq"), list | tuple):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    backend = get_algo(algo).backend
    kwargs["policy_kwargs"] = policy_kwargs_from_json(kwargs.get("policy_kwargs") or {}, backend)
    noise = hp.get("noise_type")
    if noise is not None:
        if noise != "normal":
            raise ValueError(f"noise_type must be 'normal', got {noise!r}")
        std = float(hp.get("noise_std", 0.1))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(1), np.full(1, std))
    return kwargs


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
