"""Hyperparameter checks of ``pendubot train`` and ``pendubot tune``, made before any work.

An RL Zoo entry (or a ``--config`` file) is data that SB3 and torch trust: a NaN ``gamma``
fails in the middle of training, ``net_arch: [-5]`` is a torch ``RuntimeError``,
``n_timesteps: .inf`` an ``OverflowError``, ``n_steps: 1e12`` a ``MemoryError``, and
``n_epochs: 1e9`` or ``n_timesteps: 1e30`` run until they are killed. :func:`check_hyperparams`
refuses all of them with a one-line ``ValueError`` (``TypeError`` for a wrong type) naming
the key, before the run directory is touched:

* every number, nested ones included, is finite;
* ``n_timesteps`` is an integer in ``[1, MAX_TIMESTEPS]`` (and so is ``--timesteps``, from 0);
* sizes (``n_steps``, ``batch_size``, ``n_epochs``, ``buffer_size``, ``frame_stack``, the
  ``net_arch`` widths, ...) are integers ``>= 1``; ``n_epochs`` and ``gradient_steps`` at most
  :data:`MAX_EPOCHS`;
* ``gamma``, ``gae_lambda`` in ``[0, 1]``, ``tau`` in ``(0, 1]``, ``learning_rate`` and
  ``clip_range`` ``> 0`` (or ``lin_X`` with ``X > 0``), coefficients ``>= 0``;
* a ``lin_X`` learning rate only for a learner that follows a schedule (``lr_schedule`` of
  :class:`agents.algos.AlgoSpec`: not SBX's TD3 and CrossQ, which never update their
  optimisers' rate, so that the schedule would silently be a constant);
* the memory that the buffers and networks need, estimated from these sizes
  (:func:`estimate_memory`), is at most :data:`MAX_MEMORY_BYTES`.

:func:`check_study_start` and :func:`check_study` do the same for ``pendubot tune``'s study:
an empty ``--study``, ``--trials 0`` (export only) on a storage or study that does not exist
(which opening would create), and an ``--out`` that holds another study's trial directories
(whose first trial would fail on ``trial_0000``) are refused before anything is written.

The env's own keyword arguments (``env_kwargs``: ``dt``, ``substeps``, ``episode_duration``)
are checked by the env (:mod:`pendubot_env.validation`) when it is built, also before any
work.
"""

from __future__ import annotations

import itertools
import math
import numbers
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from agents.algos import get_algo

__all__ = [
    "MAX_EPOCHS",
    "MAX_MEMORY_BYTES",
    "MAX_TIMESTEPS",
    "check_hyperparams",
    "check_study",
    "check_study_start",
    "check_timesteps",
    "estimate_memory",
]

#: Largest training budget, env-steps (the package's longest default is 3e6).
MAX_TIMESTEPS = 1_000_000_000
#: Largest ``n_epochs`` (PPO's passes over a rollout) and ``gradient_steps``.
MAX_EPOCHS = 1000
#: Largest estimated memory of a run's buffers and networks, bytes (4 GiB).
MAX_MEMORY_BYTES = 4 * 2**30

#: Keys that are sizes: integers >= 1.
_SIZES = (
    "n_steps",
    "batch_size",
    "n_epochs",
    "buffer_size",
    "frame_stack",
    "n_envs",
    "n_groups",
    "n_critics",
    "policy_delay",
    "target_update_interval",
    "n_quantiles",
)
#: Keys in [0, 1] (tau: (0, 1]).
_UNIT = ("gamma", "gae_lambda", "tau")
#: Keys >= 0.
_NON_NEGATIVE = (
    "vf_coef",
    "noise_std",
    "learning_starts",
    "eval_plants",
    "target_noise_clip",
    "target_policy_noise",
)
#: Keys > 0 (None allowed for target_kl).
_POSITIVE = ("max_grad_norm", "target_kl")
#: Floats per stored observation: the env's 6 plus room for the integral's features.
_OBS_FLOATS = 8


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _check_finite(value: Any, where: str) -> None:
    """Every number inside ``value`` (mappings, lists) is finite."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            _check_finite(v, f"{where}.{k}" if where else str(k))
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _check_finite(v, f"{where}[{i}]")
    elif _is_number(value) and not math.isfinite(float(value)):
        raise ValueError(f"hyperparameter {where} must be finite, got {value}")


def _size(value: Any, name: str, minimum: int = 1, maximum: float = math.inf) -> int:
    """An integer (an integral float too: the Zoo writes ``1e6``) in ``[minimum, maximum]``."""
    if not _is_number(value) or not float(value).is_integer():
        raise TypeError(f"hyperparameter {name} must be an integer, got {value!r}")
    n = int(value)
    if not minimum <= n <= maximum:
        top = "" if maximum == math.inf else f" and <= {maximum:,}"
        got = value if abs(n) < 10**15 else f"{float(n):.3g}"
        raise ValueError(f"hyperparameter {name} must be an integer >= {minimum}{top}, got {got}")
    return n


def check_timesteps(value: Any, name: str = "n_timesteps", minimum: int = 1) -> int:
    """A training budget: an integer in ``[minimum, MAX_TIMESTEPS]``."""
    return _size(value, name, minimum, MAX_TIMESTEPS)


def _check_schedule(value: Any, name: str) -> None:
    """A number > 0, or RL-Zoo's ``lin_X`` with ``X > 0``."""
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            value = float(value[4:])
        except ValueError:
            raise ValueError(f"hyperparameter {name} {value!r} is not lin_<number>") from None
    if not _is_number(value) or not math.isfinite(float(value)) or float(value) <= 0:
        raise ValueError(f"hyperparameter {name} must be > 0 (or 'lin_X', X > 0), got {value!r}")


def _check_ranges(hp: Mapping[str, Any]) -> None:
    for key in _UNIT:
        if key in hp and _is_number(hp[key]):
            v = float(hp[key])
            if not (0.0 < v <= 1.0 if key == "tau" else 0.0 <= v <= 1.0):
                rng = "(0, 1]" if key == "tau" else "[0, 1]"
                raise ValueError(f"hyperparameter {key} must be in {rng}, got {hp[key]}")
    for key in _NON_NEGATIVE:
        if hp.get(key) is not None and (not _is_number(hp[key]) or float(hp[key]) < 0):
            raise ValueError(f"hyperparameter {key} must be a number >= 0, got {hp[key]!r}")
    for key in _POSITIVE:
        if hp.get(key) is not None and (not _is_number(hp[key]) or float(hp[key]) <= 0):
            raise ValueError(f"hyperparameter {key} must be a number > 0, got {hp[key]!r}")
    ent = hp.get("ent_coef")
    auto = isinstance(ent, str) and ent.startswith("auto")
    if ent is not None and not auto and (not _is_number(ent) or float(ent) < 0):
        raise ValueError(f"hyperparameter ent_coef must be >= 0 (or 'auto'), got {ent!r}")
    for key in ("learning_rate", "clip_range"):
        if key in hp:
            _check_schedule(hp[key], key)


def _net_arch(hp: Mapping[str, Any]) -> dict[str, list[int]]:
    """The layer widths per network (``pi``, ``vf``, ``qf``) of ``policy_kwargs.net_arch``."""
    arch = (hp.get("policy_kwargs") or {}).get("net_arch")
    if arch is None:
        return {"pi": [64, 64], "vf": [64, 64], "qf": [256, 256]}
    nets = dict(arch) if isinstance(arch, Mapping) else {"pi": arch, "vf": arch, "qf": arch}
    out = {}
    for name, widths in nets.items():
        if not isinstance(widths, list | tuple):
            raise TypeError(f"hyperparameter net_arch.{name} must be a list of widths")
        out[str(name)] = [_size(w, f"net_arch.{name}[{i}]") for i, w in enumerate(widths)]
    return out


def _mlp_params(n_in: int, widths: list[int]) -> int:
    dims = [n_in, *widths, 1]
    return sum((a + 1) * b for a, b in itertools.pairwise(dims))


def estimate_memory(algo: str, hp: Mapping[str, Any], n_envs: int) -> int:
    """The bytes that a run's rollout or replay buffer and its networks need, about (float32:
    the buffers' observations, actions and per-step scalars; the parameters four times, for
    their gradients and Adam's two moments; a minibatch's activations three times)."""
    spec = get_algo(algo)
    obs = _OBS_FLOATS * _size(hp.get("frame_stack", 1), "frame_stack")
    nets = _net_arch(hp)
    if spec.replay_buffer:
        steps = _size(hp.get("buffer_size", 1_000_000), "buffer_size")
        buffer = steps * (2 * obs + 4)
        critics = _size(hp.get("n_critics", 2), "n_critics")
        q = _mlp_params(obs + 1, nets.get("qf", [256, 256]))
        params = 2 * _mlp_params(obs, nets.get("pi", [256, 256])) + 2 * critics * q
        default_batch = 256
    else:
        steps = _size(hp.get("n_steps", 2048), "n_steps") * n_envs
        buffer = steps * (obs + 7)
        params = _mlp_params(obs, nets.get("pi", [64, 64])) + _mlp_params(obs, nets.get("vf", [64]))
        default_batch = 64
    batch = _size(hp.get("batch_size", default_batch), "batch_size")
    widest = max([obs, *(w for ws in nets.values() for w in ws)])
    activations = 3 * batch * widest * (1 + max(len(ws) for ws in nets.values()))
    return 4 * (buffer + 4 * params + activations + n_envs * obs)


def check_hyperparams(
    algo: str, hp: Mapping[str, Any], *, n_envs: int | None = None, timesteps: int | None = None
) -> None:
    """Refuse hyperparameters that would fail or never end (see the module docstring).

    Parameters
    ----------
    algo : str
        A name of :data:`agents.algos.ALGORITHMS`.
    hp : mapping
        Resolved hyperparameters (:func:`agents.rl.config.load_hyperparams`).
    n_envs, timesteps : int, optional
        The command line's ``--n-envs`` and ``--timesteps`` (None: the entry's).

    Raises
    ------
    ValueError, TypeError
        One line naming the key, the value and the bound.
    """
    _check_finite(hp, "")
    if "n_timesteps" in hp:
        check_timesteps(hp["n_timesteps"])
    if timesteps is not None:
        check_timesteps(timesteps, "timesteps", minimum=0)
    for key in _SIZES:
        if key in hp:
            _size(hp[key], key)
    for key in ("n_epochs", "gradient_steps"):
        if key in hp and hp[key] != -1:  # gradient_steps -1: as many as env-steps collected
            _size(hp[key], key, 1, MAX_EPOCHS)
    _check_ranges(hp)
    lr = hp.get("learning_rate")
    if not get_algo(algo).lr_schedule and isinstance(lr, str) and lr.startswith("lin_"):
        raise ValueError(
            f"{algo} does not apply a learning-rate schedule (SBX never updates its "
            f"optimiser's rate): learning_rate {lr!r} would train at {lr[4:]} throughout; give "
            "a number"
        )
    envs = _size(n_envs if n_envs is not None else hp.get("n_envs", 1), "n_envs")
    need = estimate_memory(algo, hp, envs)
    if need > MAX_MEMORY_BYTES:
        raise ValueError(
            f"the run would need about {need / 2**30:,.1f} GiB for its buffers and networks "
            f"(n_envs {envs}); the limit is {MAX_MEMORY_BYTES / 2**30:g} GiB: lower n_steps, "
            "n_envs, buffer_size, batch_size, frame_stack or the net_arch widths"
        )


# ------------------------------------------------------------------------ tune's study
_TRIAL_DIR = re.compile(r"trial_(\d+)")


def _storage_file(url: str) -> Path | None:
    """The local file of a SQLite or journal storage URL (None: a server, or in memory)."""
    if url.startswith("journal:"):
        return Path(url[len("journal:") :].removeprefix("//"))
    if url.startswith("sqlite:") and ":///" in url:
        target = url.split(":///", 1)[1]
        return Path(target) if target and target != ":memory:" else None
    return None


def check_study_start(url: str, name: str, trials: int) -> None:
    """Before the storage is opened: a study name, and for ``--trials 0`` (export only) a
    storage file that exists (opening a SQLite or journal storage creates its file).
    ``ValueError`` otherwise."""
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"--study must be a non-empty name, got {name!r}")
    if trials == 0:
        path = _storage_file(url)
        in_memory = url.startswith("sqlite:") and path is None
        if in_memory or (path is not None and not path.is_file()):
            raise ValueError(
                f"--trials 0 reads an existing study, and storage {url!r} does not exist "
                "(give the --storage/--out of the study, or --trials N to run one)"
            )


def check_study(storage: Any, name: str, out: Path, trials: int) -> None:
    """Once the storage is open, before the study is created or joined: for ``--trials 0``
    the study exists, and every ``trial_NNNN`` directory in ``out`` is a trial of this
    study (a second study into the same ``--out`` would fail on ``trial_0000``).

    ``storage`` is an Optuna storage. The directories are listed before the trials are
    read: a worker of the same study creates a trial before its directory, so a trial
    directory made by a concurrent worker is always one of the trials read.
    """
    dirs = sorted(d.name for d in Path(out).glob("trial_*") if _TRIAL_DIR.fullmatch(d.name))
    try:
        study_id = storage.get_study_id_from_name(name)
    except KeyError:
        study_id = None
    if study_id is None and trials == 0:
        raise ValueError(f"study {name!r} does not exist in the storage; --trials 0 reads one")
    if not dirs:
        return
    trials_known = [] if study_id is None else storage.get_all_trials(study_id, deepcopy=False)
    known = {t.number for t in trials_known}
    foreign = [d for d in dirs if int(d.removeprefix("trial_")) not in known]
    if foreign:
        raise ValueError(
            f"--out {out} holds trial directories that are not trials of study {name!r} "
            f"({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}): another study's; "
            "choose another --out, or the --study and --storage that wrote them"
        )
