"""Saving and loading Stable-Baselines3 (and SBX) agents for ``PendubotTrack-v0``.

A model written by :func:`save_agent` (``pendubot train`` uses it) is an ordinary SB3 zip
with one extra member, ``pendubot.json``: the env id, the env's keyword arguments, the
observation and action spaces, the algorithm, the policy's keyword arguments in plain JSON
and, if the training used ``VecNormalize``, its observation statistics. One file is thus a
self-contained agent: :func:`load_agent` checks it against the installed env and returns a
:class:`SB3Agent` whose ``predict`` takes *raw* observations.

An SBX (JAX) model (the ``sbx_*`` algorithms, :data:`agents.algos.BACKENDS`) is a zip of the same
``pendubot.json`` and its networks' states in msgpack (:mod:`agents.policies.sbx_models`):
:func:`save_agent` writes it, :func:`read_metadata` and :func:`load_agent` check and load it as
they do an SB3 zip, with the same one-line errors. A file written by SBX's own ``save`` (its
JAX parameters pickled inside ``data``, no ``pendubot.json``) is refused with a line saying so.

Security
--------
A model file that cannot be loaded (corrupt, crafted, written by another SB3) is a
one-line ``ValueError``, never a traceback of SB3 or torch; so are observation statistics
that would make ``predict`` return NaN (a NaN ``clip_obs`` or mean, a negative variance).
An SB3 zip can hold cloudpickled Python objects (the policy class, schedules, spaces), and
``BaseAlgorithm.load`` unpickles them, which can run arbitrary code. :func:`load_agent`
passes SB3 a replacement (``custom_objects``) for every pickled entry it knows, rebuilt from
the JSON metadata, so no cloudpickle payload of a well-formed file is ever deserialised, and
it refuses files with pickled entries it does not know; the weights are read by SB3 with
``torch.load(weights_only=True)``. This narrows the attack surface but is not a sandbox:
**only load model files you trust.** The ``vecnormalize.pkl`` that ``pendubot train`` also
writes (for resuming training with SB3) is a pickle and is never read here.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import pickle
import sys
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from numpy.typing import NDArray
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer
from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

import pendubot_env
from agents.algos import ALGORITHMS, AlgoSpec, get_algo
from agents.outputs import atomic_path
from agents.policies.frequency_obs import check_frequencies
from agents.policies.obs_history import ObservationHistory
from agents.policies.residual import (
    EXPERT_NAME,
    RESIDUAL_FEATURES,
    ExpertBank,
    ResidualPolicy,
    check_bound,
    check_gate,
    residual_metadata,
    residual_observation_space,
)
from agents.zoo import zoo_run_metadata
from pendubot_env import ENV_ID, ENV_KWARGS
from pendubot_env.env import OBS_HIGH, OBS_LOW
from pendubot_env.params import ExosystemParams, PendubotParams

__all__ = [
    "ALGOS",
    "METADATA_NAME",
    "PredictOnlyOptimizer",
    "SB3Agent",
    "env_kwargs_to_json",
    "load_agent",
    "read_metadata",
    "save_agent",
    "shipped_agents",
    "shipped_algorithms",
    "spec_of",
]


class _Classes(Mapping[str, type[BaseAlgorithm]]):
    """Algorithm name -> class: the SB3 ones imported now, the SBX ones (jax) on first use."""

    def __init__(self) -> None:
        self._cache = {n: s.sb3_class() for n, s in ALGORITHMS.items() if s.backend == "sb3"}

    def __getitem__(self, name: str) -> type[BaseAlgorithm]:
        if name not in self._cache:
            self._cache[name] = ALGORITHMS[name].sb3_class()
        return self._cache[name]

    def __contains__(self, name: object) -> bool:
        return name in ALGORITHMS

    def __iter__(self) -> Iterator[str]:
        return iter(ALGORITHMS)

    def __len__(self) -> int:
        return len(ALGORITHMS)


#: Algorithm name -> class (from the registry, :data:`agents.algos.ALGORITHMS`); an SBX class
#: is imported (with jax) when first looked up.
ALGOS: Mapping[str, type[BaseAlgorithm]] = _Classes()
#: Name of the metadata member inside the model zip.
METADATA_NAME = "pendubot.json"
#: The member of an SBX model zip with its networks' states (:mod:`agents.policies.sbx_models`).
SBX_STATE_NAME = "sbx_state.msgpack"
#: Version of the metadata layout.
METADATA_FORMAT = 1
#: Directory of the agents shipped with the package, and its manifest.
SHIPPED_DIR = Path(__file__).resolve().parents[1] / "shipped"
SHIPPED_MANIFEST = SHIPPED_DIR / "manifest.json"

_ACTIVATIONS: dict[str, type[th.nn.Module]] = {
    "relu": th.nn.ReLU,
    "tanh": th.nn.Tanh,
    "elu": th.nn.ELU,
    "gelu": th.nn.GELU,
    "leaky_relu": th.nn.LeakyReLU,
}
#: Pickled entries of an SB3 zip that prediction does not need: replaced by ``None``.
_DROPPED = frozenset(
    {
        "_last_obs",
        "_last_episode_starts",
        "_last_original_obs",
        "ep_info_buffer",
        "ep_success_buffer",
        "env",
        "action_noise",
    }
)

FloatArray = NDArray[np.float64]


# ----------------------------------------------------------------------------- JSON helpers
def env_kwargs_to_json(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The keyword arguments of :class:`~pendubot_env.env.PendubotTrackEnv` as plain JSON.

    ``params`` and ``exo`` dataclasses become dicts of their fields and tuples become lists;
    anything else must already be a JSON scalar (a ``TypeError`` names the key otherwise).
    """
    out: dict[str, Any] = {}
    for key, value in env_kwargs.items():
        if isinstance(value, PendubotParams | ExosystemParams):
            out[key] = dataclasses.asdict(value)
        elif isinstance(value, tuple | list):
            out[key] = [float(v) for v in value]
        elif value is None or isinstance(value, bool | int | float | str):
            out[key] = value
        elif isinstance(value, Mapping):
            out[key] = {str(k): float(v) for k, v in value.items()}
        else:
            raise TypeError(f"env kwarg {key!r} is not JSON-serialisable: {type(value).__name__}")
    return out


def _activations(backend: str) -> Mapping[str, Any]:
    """Activation names -> torch classes (SB3) or flax functions (SBX)."""
    if backend == "sbx":
        from agents.policies.sbx_models import ACTIVATIONS

        return ACTIVATIONS
    return _ACTIVATIONS


def policy_kwargs_to_json(policy_kwargs: Mapping[str, Any], backend: str = "sb3") -> dict[str, Any]:
    """SB3 ``policy_kwargs`` with the activation class replaced by its name (JSON only);
    ``backend`` ``"sbx"``: SBX's, whose activation is a flax function."""
    table = _activations(backend)
    out: dict[str, Any] = {}
    for key, value in policy_kwargs.items():
        if key == "activation_fn":
            names = [n for n, cls in table.items() if cls is value]
            if not names:
                raise TypeError(f"unsupported activation_fn {value!r}; use one of {list(table)}")
            out[key] = names[0]
        else:
            json.dumps(value)  # raises TypeError for anything that is not plain data
            out[key] = value
    return out


def policy_kwargs_from_json(data: Mapping[str, Any], backend: str = "sb3") -> dict[str, Any]:
    """Inverse of :func:`policy_kwargs_to_json`."""
    out = dict(data)
    if "activation_fn" in out:
        table = _activations(backend)
        name = out["activation_fn"]
        if name not in table:
            raise ValueError(f"activation_fn must be one of {list(table)}, got {name!r}")
        out["activation_fn"] = table[name]
    return out


def _space_json(low: NDArray[Any], high: NDArray[Any]) -> dict[str, Any]:
    return {"shape": list(low.shape), "low": low.tolist(), "high": high.tolist()}


def _model_space(space: Any, name: str) -> dict[str, Any]:
    low, high = getattr(space, "low", None), getattr(space, "high", None)
    if low is None or high is None:
        raise TypeError(f"the model's {name} must be a Box, got {space!r}")
    return _space_json(np.asarray(low), np.asarray(high))


def _env_space() -> Any:
    from gymnasium import spaces

    return spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)


def _expected_spaces(
    residual: bool = False, history: ObservationHistory | None = None
) -> dict[str, dict[str, Any]]:
    if residual:  # the env's observation and the expert's action (agents.policies.residual)
        box = residual_observation_space()
        obs = _space_json(np.asarray(box.low), np.asarray(box.high))
    elif (
        history is not None
    ):  # the frames (with the integral), stacked (agents.policies.obs_history)
        box = history.observation_space(_env_space())
        obs = _space_json(np.asarray(box.low), np.asarray(box.high))
    else:
        obs = _space_json(OBS_LOW, OBS_HIGH)
    return {
        "observation_space": obs,
        "action_space": _space_json(np.array([-1.0], np.float32), np.array([1.0], np.float32)),
    }


# ----------------------------------------------------------------------------------- saving
def save_agent(
    model: BaseAlgorithm,
    path: str | Path,
    *,
    algo: str,
    env_kwargs: Mapping[str, Any],
    obs_rms: Any = None,
    clip_obs: float = 10.0,
    epsilon: float = 1e-8,
    extra: Mapping[str, Any] | None = None,
    env_id: str = ENV_ID,
    residual_bound: float | None = None,
    residual_gate: float | None = None,
    observation_history: ObservationHistory | None = None,
) -> Path:
    """Save ``model`` as an SB3 zip and add the ``pendubot.json`` metadata to it, atomically.

    The zip is written to a temporary file in the target's directory and moved onto
    ``path`` once the metadata is in (:func:`agents.outputs.atomic_path`): ``path`` holds the
    previous complete file or the new one, never a model without its metadata.

    Parameters
    ----------
    model : BaseAlgorithm
        An instance of a class of :data:`agents.algos.ALGORITHMS`.
    path : str or Path
        Target file; ``.zip`` is appended if missing (as SB3 does).
    algo : str
        A name of :data:`agents.algos.ALGORITHMS`; must match the class of ``model``.
    env_kwargs : mapping
        The keyword arguments the training env was built with (``dt``,
        ``episode_duration``, ...); recorded, not interpreted.
    obs_rms : RunningMeanStd, optional
        ``VecNormalize.obs_rms`` if the observations were normalised during training.
    clip_obs, epsilon : float
        ``VecNormalize``'s ``clip_obs`` and ``epsilon``.
    extra : mapping, optional
        More JSON-able information (method name, seed, budget, ...), stored under "extra".
    env_id : str
        The registered id the model was trained on (a key of ``pendubot_env.ENV_KWARGS``).
    residual_bound : float, optional
        For a residual agent (:mod:`agents.policies.residual`): its bound, N m, recorded as the
        ``"residual"`` record, which makes :func:`load_agent` return expert + residual.
    residual_gate : float, optional
        The residual's surface gate ``sigma_0`` (:func:`agents.policies.residual.surface_gate`).
    observation_history : ObservationHistory, optional
        The frame stack and/or error integral the model was trained with
        (:mod:`agents.policies.obs_history`), recorded as ``"observation_history"``; ``obs_rms`` is
        then that of one frame.

    Returns
    -------
    Path
        The written file.
    """
    algo = _check_algo(algo)
    backend = ALGORITHMS[algo].backend
    if env_id not in ENV_KWARGS:
        raise ValueError(f"env_id must be one of {sorted(ENV_KWARGS)}, got {env_id!r}")
    if not isinstance(model, ALGOS[algo]):
        raise TypeError(f"model is a {type(model).__name__}, not a {ALGOS[algo].__name__}")
    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_name(path.name + ".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    norm = None
    if obs_rms is not None:
        norm = {
            "mean": np.asarray(obs_rms.mean, dtype=np.float64).tolist(),
            "var": np.asarray(obs_rms.var, dtype=np.float64).tolist(),
            "clip_obs": float(clip_obs),
            "epsilon": float(epsilon),
        }
    meta: dict[str, Any] = {
        "format": METADATA_FORMAT,
        "env_id": env_id,
        "package_version": pendubot_env.__version__,
        "algo": algo,
        "env_kwargs": env_kwargs_to_json(env_kwargs),
        "observation_space": _model_space(model.observation_space, "observation_space"),
        "action_space": _model_space(model.action_space, "action_space"),
        "policy_kwargs": policy_kwargs_to_json(model.policy_kwargs, backend),
        "obs_normalization": norm,
        "extra": dict(extra or {}),
    }
    if backend != "sb3":
        meta["backend"] = backend
        # SB3 keeps the step count in its zip's data; an SBX file has no data member
        meta["num_timesteps"] = int(model.num_timesteps)
    if residual_bound is not None:
        meta["residual"] = residual_metadata(check_bound(residual_bound), residual_gate)
    if observation_history is not None:
        if residual_bound is not None:
            raise ValueError("a residual agent cannot have an observation history")
        meta["observation_history"] = observation_history.to_json()
    text = json.dumps(meta, indent=1, allow_nan=False)
    # the SB3 zip and its metadata go to a temporary file that replaces ``path`` only when
    # both are complete: an interrupt never leaves a model that load_agent rejects
    with atomic_path(path) as tmp:
        if backend == "sbx":  # the networks' states in msgpack, no pickle (sbx_models)
            from agents.policies.sbx_models import write_sbx

            write_sbx(model, tmp, {METADATA_NAME: text})
            return path
        model.save(tmp)
        with zipfile.ZipFile(tmp, "a", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(METADATA_NAME, text)
    return path


# ---------------------------------------------------------------------------------- loading
def _check_algo(algo: str) -> str:
    return get_algo(algo).name


def spec_of(model: BaseAlgorithm) -> AlgoSpec:
    """The registry entry of ``model``'s class (``TypeError`` for a class not in it); an
    algorithm whose module is not imported yet (SBX before its first use) is none."""
    for spec in ALGORITHMS.values():
        module = sys.modules.get(spec.module)
        if module is not None and type(model) is getattr(module, spec.cls.partition(":")[2], None):
            return spec
    raise TypeError(
        f"model must be one of {[s.cls for s in ALGORITHMS.values()]}, got {type(model).__name__}"
    )


def _resolve_path(path: str | Path) -> Path:
    p = Path(path)
    if p.is_dir():
        p = p / "model.zip"
    elif not p.exists() and p.suffix != ".zip" and p.with_name(p.name + ".zip").exists():
        p = p.with_name(p.name + ".zip")
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    return p


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The ``pendubot.json`` metadata of a model zip (or of ``DIR/model.zip``), checked.

    A model that ``python -m rl_zoo3.train`` wrote (``DIR/ENV.zip`` or ``DIR/best_model.zip``
    with the Zoo's record ``DIR/ENV/args.yml``) has no ``pendubot.json``: its metadata is
    built from the Zoo's record (env id, algorithm, env kwargs, ``vecnormalize.pkl``'s
    observation statistics, read without unpickling code) and the SB3 data's plain-JSON
    ``policy_kwargs`` (:mod:`agents.zoo`); its spaces are checked by shape.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If the file is not a complete zip (truncated, corrupt: every member's CRC is
        checked), has no metadata (neither written by :func:`save_agent` nor by the Zoo), or
        was made for another env id, env version or spaces.
    """
    p = _resolve_path(path)
    try:
        with zipfile.ZipFile(p) as archive:
            bad = archive.testzip()
            if bad is not None:
                raise ValueError(f"{p}: member {bad!r} is corrupt (CRC mismatch)")
            names = set(archive.namelist())
            meta = json.loads(archive.read(METADATA_NAME)) if METADATA_NAME in names else None
            backend = _backend_of(meta)
            required = (
                {METADATA_NAME, SBX_STATE_NAME} if backend == "sbx" else {"data", "policy.pth"}
            )
            missing = required - names
            if missing:
                raise ValueError(_incomplete(p, archive, backend, missing))
            data = json.loads(archive.read("data")) if backend == "sb3" else {}
            if meta is None:
                meta = _zoo_metadata(p, data)
    except zipfile.BadZipFile as err:
        raise ValueError(f"{p} is not a valid zip file (truncated or corrupt): {err}") from None
    except (OSError, EOFError, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{p} could not be read (truncated or corrupt): {err}") from None
    _check_metadata(meta, data, p)
    return dict(meta)


def _backend_of(meta: Any) -> str:
    """The back-end of the file's metadata: that of its algorithm (``"sb3"`` for anything
    else, which :func:`_check_metadata` then judges)."""
    algo = meta.get("algo") if isinstance(meta, dict) else None
    spec = ALGORITHMS.get(algo) if isinstance(algo, str) else None
    return "sb3" if spec is None else spec.backend


def _incomplete(p: Path, archive: zipfile.ZipFile, backend: str, missing: set[str]) -> str:
    """The one line for a zip without the members its back-end needs; a zip that SBX's own
    ``save`` wrote (``data`` holding the pickled policy, no ``policy.pth``) is named as such."""
    if backend == "sbx":
        return (
            f"{p} is not a complete SBX model of pendubot's save_agent (truncated or corrupt): "
            f"missing {sorted(missing)}"
        )
    if SBX_STATE_NAME in archive.namelist():
        return (
            f"{p} holds an SBX state but no {METADATA_NAME} (truncated, or not written by "
            f"save_agent): missing [{METADATA_NAME!r}]"
        )
    if missing == {"policy.pth"} and METADATA_NAME not in archive.namelist():
        try:
            data = json.loads(archive.read("data"))
        except (ValueError, UnicodeDecodeError):
            data = None
        if isinstance(data, dict) and "policy" in data:  # SB3 never saves its policy in data
            return (
                f"{p} was saved by SBX's own save: its JAX parameters are pickled inside "
                "'data' and it has no pendubot.json, so its env cannot be checked and loading "
                "it would unpickle code; if you trust it, load it with sbx's ALGO.load and "
                "write it again with agents.policies.sb3_models.save_agent(model, path, "
                "algo='sbx_...', env_kwargs=...)"
            )
    return (
        f"{p} is not a complete SB3 model (truncated, corrupt or not an SB3 zip): "
        f"missing {sorted(missing)}"
    )


def _policy_kwargs_from_data(data: Mapping[str, Any]) -> dict[str, Any]:
    """``policy_kwargs`` from the plain-JSON fields SB3 writes next to their pickle."""
    entry = data.get("policy_kwargs")
    if not isinstance(entry, dict):
        return {}
    out: dict[str, Any] = {}
    for key, value in entry.items():
        if key.startswith(":"):
            continue
        if key == "activation_fn":
            names = [
                n
                for n, cls in _ACTIVATIONS.items()
                if isinstance(value, str) and value.endswith(f".{cls.__name__}'>")
            ]
            if not names:
                raise ValueError(f"unsupported activation_fn {value!r} in the SB3 data")
            out[key] = names[0]
        elif isinstance(value, str) and value.startswith("<"):
            raise ValueError(f"policy_kwargs {key!r} = {value} cannot be rebuilt without a pickle")
        else:
            out[key] = value
    return out


def _zoo_metadata(p: Path, data: Mapping[str, Any]) -> dict[str, Any]:
    """Metadata for a model that ``python -m rl_zoo3.train`` wrote (:mod:`agents.zoo`)."""
    zoo = zoo_run_metadata(p, "auto", ENV_KWARGS)
    if zoo is None:
        raise ValueError(
            f"{p} has no {METADATA_NAME}: it was not written by pendubot's save_agent "
            "(pendubot train), nor is it in an RL Zoo run directory (ENV/args.yml beside it), "
            "so its env and spaces cannot be checked"
        )
    # the spaces: their shapes are checked against the SB3 data's by _check_metadata
    return {
        "format": METADATA_FORMAT,
        **_expected_spaces(),
        **zoo,
        "policy_kwargs": _policy_kwargs_from_data(data) or zoo["policy_kwargs"],
    }


def _same(a: Any, b: Any) -> bool:
    try:
        x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return bool(x.shape == y.shape and np.allclose(x, y))


def _check_metadata(meta: Any, data: Any, p: Path) -> None:
    if not isinstance(meta, dict) or meta.get("format") != METADATA_FORMAT:
        fmt = meta.get("format") if isinstance(meta, dict) else meta
        raise ValueError(f"{p}: unsupported metadata format {fmt!r}")
    env_id = meta.get("env_id")
    if env_id not in ENV_KWARGS:
        raise ValueError(
            f"{p} was trained on env {env_id!r}; this package provides {sorted(ENV_KWARGS)} "
            "(another env id or version: retrain it on one of these)"
        )
    residual = meta.get("residual")
    if residual is not None:
        ok = isinstance(residual, dict) and residual.get("features") == list(RESIDUAL_FEATURES)
        ok = ok and residual.get("expert") == EXPERT_NAME
        if not ok:
            raise ValueError(
                f"{p}: residual record {residual!r} is not one this package writes "
                f"(expert {EXPERT_NAME!r}, features {list(RESIDUAL_FEATURES)})"
            )
        try:
            check_bound(residual.get("bound"))
            check_gate(residual.get("gate"))
        except (TypeError, ValueError) as err:
            raise ValueError(f"{p}: {err}") from None
    history = history_of(meta, p)
    if history is not None and residual is not None:
        raise ValueError(f"{p}: a residual agent cannot have an observation history")
    expected = _expected_spaces(residual is not None, history)
    for key, want in expected.items():
        got = meta.get(key)
        if (
            not isinstance(got, dict)
            or got.get("shape") != want["shape"]
            or not (_same(got.get("low"), want["low"]) and _same(got.get("high"), want["high"]))
        ):
            raise ValueError(f"{p}: {key} {got} does not match {env_id}'s {want}")
        # the SB3 data records the space's shape in plain JSON next to its pickle
        stored = data.get(key, {}) if isinstance(data, dict) else {}
        if isinstance(stored, dict) and stored.get("_shape") not in (None, want["shape"]):
            raise ValueError(
                f"{p}: the SB3 {key} has shape {stored.get('_shape')}, the metadata {want['shape']}"
            )
    if meta.get("algo") not in ALGOS:
        raise ValueError(f"{p}: metadata algo {meta.get('algo')!r} is not one of {sorted(ALGOS)}")
    norm = meta.get("obs_normalization")
    if norm is not None:
        n = expected["observation_space"]["shape"][0]
        if history is not None:  # VecNormalize sits under VecFrameStack: one frame's statistics
            n = history.frame_dim(len(OBS_LOW))
        ok = isinstance(norm, dict) and all(
            len(np.asarray(norm.get(k, []), dtype=np.float64).reshape(-1)) == n
            for k in ("mean", "var")
        )
        if not ok:
            raise ValueError(f"{p}: obs_normalization must hold mean and var of length {n}")
        _check_statistics(norm, p)


def _check_statistics(norm: Mapping[str, Any], p: Path) -> None:
    """Observation statistics that normalise to finite numbers: ``predict`` would return NaN
    for every observation otherwise (a NaN mean or ``clip_obs``, a negative variance)."""
    try:
        mean, var = (np.asarray(norm[k], dtype=np.float64) for k in ("mean", "var"))
        clip, eps = float(norm.get("clip_obs", 10.0)), float(norm.get("epsilon", 1e-8))
    except (TypeError, ValueError):
        raise ValueError(f"{p}: obs_normalization must hold numbers") from None
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var))):
        raise ValueError(f"{p}: obs_normalization mean and var must be finite (no NaN or inf)")
    if not (math.isfinite(eps) and eps >= 0.0 and np.all(var >= 0.0) and np.all(var + eps > 0)):
        raise ValueError(
            f"{p}: obs_normalization var must be >= 0 and var + epsilon > 0, got var "
            f"{var.tolist()}, epsilon {eps}"
        )
    if not (math.isfinite(clip) and clip > 0.0):
        raise ValueError(f"{p}: obs_normalization clip_obs must be finite and > 0, got {clip}")


def history_of(meta: Mapping[str, Any], p: Path | str = "model") -> ObservationHistory | None:
    """The :class:`agents.policies.obs_history.ObservationHistory` a model's metadata records, if
    any."""
    record = meta.get("observation_history")
    if record is None:
        return None
    try:
        if not isinstance(record, dict):
            raise ValueError(f"observation_history must be a mapping, got {record!r}")
        return ObservationHistory.from_json(record)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{p}: {err}") from None


def _observation_space(meta: Mapping[str, Any], p: Path) -> Any:
    """The model's observation space: the env's, a residual agent's or an observation
    history's (checked against the metadata by :func:`_check_metadata`)."""
    history = history_of(meta, p)
    if meta.get("residual"):
        return residual_observation_space()
    if history is not None:
        return history.observation_space(_env_space())
    return _env_space()


class PredictOnlyOptimizer:
    """The optimiser of the policy of a model that :func:`load_agent` loads, which only
    predicts (its learning rate is 0): it holds the saved optimiser state and refuses to step.

    Building torch's optimiser imports ``torch._dynamo`` (``Optimizer.add_param_group`` is
    wrapped to disable it), 1.2 CPU s, most of the load of a small MLP model. The saved
    state (``policy.optimizer.pth``) is kept as read (``state_dict`` returns it, so the model
    saves the optimiser as it loaded it). To train a saved model further, load it with SB3's
    own ``load``.
    """

    def __init__(self, params: Any = None, **kwargs: Any) -> None:
        del params, kwargs  # nothing to optimise
        self._state: dict[str, Any] = {}

    def load_state_dict(self, state_dict: Mapping[str, Any], strict: bool = True) -> None:
        """Keep ``state_dict`` (SB3's loader passes ``strict``, as to a module)."""
        del strict
        self._state = dict(state_dict)

    def state_dict(self) -> dict[str, Any]:
        """The saved state, as loaded."""
        return self._state

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Refused: see :meth:`step`."""
        del set_to_none
        self.step()

    def step(self, closure: Any = None) -> None:
        """Refused: a model loaded by :func:`load_agent` only predicts."""
        del closure
        raise RuntimeError(
            "a model loaded by load_agent only predicts (learning rate 0, no optimiser); "
            "load it with stable-baselines3's own load to train it"
        )


def _custom_objects(
    algo: str, meta: Mapping[str, Any], data: Mapping[str, Any], p: Path
) -> dict[str, Any]:
    """Replacements for every cloudpickled entry of the zip's ``data`` (see module docstring)."""
    cls = ALGOS[algo]
    probe = pendubot_env.PendubotTrackEnv()
    obs_space = _observation_space(meta, p)
    known: dict[str, Any] = {
        "policy_class": cls.policy_aliases[ALGORITHMS[algo].policy],
        "policy_kwargs": {
            **policy_kwargs_from_json(meta.get("policy_kwargs", {})),
            "optimizer_class": PredictOnlyOptimizer,
        },
        "observation_space": obs_space,
        "action_space": probe.action_space,
        "lr_schedule": lambda _progress: 0.0,
        "learning_rate": 0.0,
        "clip_range": 0.2,
        "clip_range_vf": None,
        "rollout_buffer_class": RolloutBuffer,
        "replay_buffer_class": ReplayBuffer,
        "train_freq": TrainFreq(1, TrainFrequencyUnit.STEP),
        # TQC stores its (numpy float) target entropy pickled; prediction does not use it
        "target_entropy": -1.0,
        # prediction needs no replay memory
        "buffer_size": 1,
    }
    # what SB3 never saves (the device, the policy object, the buffers): loaded, such an
    # entry would replace the model's own attribute
    excluded = set(cls._excluded_save_params(cls.__new__(cls)))
    out: dict[str, Any] = {}
    for key, value in data.items():
        pickled = isinstance(value, dict) and ":serialized:" in value
        if key in excluded and key not in _DROPPED:
            raise ValueError(f"{p}: the SB3 data holds {key!r}, which SB3 never saves; refusing it")
        if key in known:
            out[key] = known[key]
        elif key in _DROPPED:
            out[key] = None
        elif pickled:
            raise ValueError(
                f"{p}: unexpected pickled entry {key!r} in the SB3 data; refusing to unpickle it"
            )
    return out


def deterministic_action(model: BaseAlgorithm, obs: NDArray[np.float32]) -> NDArray[np.float32]:
    """The deterministic action of a memoryless SB3 MLP policy, without ``predict``'s
    per-call overhead (about a third of the cost for a batch of a few observations).

    Equal to ``model.predict(obs, deterministic=True)[0]`` for a ``Box(-1, 1)`` action space
    (tested), by the registry's actor kind (:data:`agents.algos.ACTOR_KINDS`): PPO's Gaussian
    mean clipped to [-1, 1], the squashed mean of SAC, TQC and CrossQ, TD3's actor. A
    recurrent policy (RecurrentPPO) needs its state: use ``predict``. An SBX model's is its
    ``predict(obs, deterministic=True)`` (jit-compiled already), on the batch padded to a
    power of two of rows (:func:`agents.policies.sbx_models.sbx_action`: a compile per
    bucket, not per batch size).

    Parameters
    ----------
    obs : ndarray, float32, shape (6,) or (N, 6)
        The policy's input (already normalised if the model was trained on normalised obs).

    Returns
    -------
    ndarray, float32, shape (1,) or (N, 1)
    """
    spec = spec_of(model)
    kind = spec.actor
    x = np.asarray(obs, dtype=np.float32)
    unbatched = x.ndim == 1
    if spec.backend == "sbx":  # the SBX policy's own deterministic action (sbx_models)
        from agents.policies.sbx_models import sbx_action

        return _as_action(sbx_action(model, x.reshape(-1, x.shape[-1])), unbatched)
    # evaluation mode, as predict() sets it: CrossQ's batch renormalisation must use its
    # running statistics, not those of this batch (restored after, mid-training)
    was_training = bool(model.policy.training)
    if not was_training:  # set_training_mode walks every module: a third of a small call
        return _as_action(_deterministic(model, kind, x), unbatched)
    model.policy.set_training_mode(False)
    try:
        out = _deterministic(model, kind, x)
    finally:
        model.policy.set_training_mode(was_training)
    return _as_action(out, unbatched)


def _as_action(out: NDArray[Any], unbatched: bool) -> NDArray[np.float32]:
    out = np.asarray(out, dtype=np.float32)
    return out.reshape(-1) if unbatched else out


def _deterministic(model: BaseAlgorithm, kind: str, x: NDArray[np.float32]) -> NDArray[Any]:
    with th.no_grad():
        t = th.as_tensor(x.reshape(-1, x.shape[-1]))
        if kind == "gaussian":
            pol: Any = model.policy
            latent = pol.mlp_extractor.forward_actor(pol.pi_features_extractor(t))
            out = th.clamp(pol.action_net(latent), -1.0, 1.0).numpy()
        elif kind in ("squashed", "deterministic"):
            actor: Any = model.actor  # type: ignore[attr-defined]
            a = actor(t, deterministic=True) if kind == "squashed" else actor(t)
            out = model.policy.unscale_action(a.numpy())  # as predict() does (float rounding)
        else:
            raise TypeError(
                f"{type(model).__name__} is recurrent: its action needs the state (use predict)"
            )
    return np.asarray(out)


def history_action(
    model: BaseAlgorithm,
    history: ObservationHistory,
    observation: NDArray[Any],
    state: Any,
    episode_start: Any,
    normalize: Any,
    deterministic: bool,
    alpha: Any = None,
) -> tuple[NDArray[np.float32], Any]:
    """The action of a model trained with an observation history, for raw observations
    ``(N, D)``: the inputs rebuilt by
    :meth:`~agents.policies.obs_history.ObservationHistory.inputs` (``normalize``: one frame's
    saved ``VecNormalize`` transform; ``alpha``: the reference frequency, for a history that
    appends it), then the deterministic action or a sample.
    Returns the actions ``(N, 1)`` and the new :class:`agents.policies.obs_history.HistoryState`."""
    x, state = history.inputs(observation, state, episode_start, normalize, alpha)
    if deterministic:
        action = deterministic_action(model, x)
    else:
        action, _ = model.predict(x, deterministic=False)
    return np.asarray(action, dtype=np.float32), state


class SB3Agent:
    """An SB3 model behind SB3's ``predict``, taking raw ``PendubotTrack-v0`` observations.

    Attributes
    ----------
    algo : str
        A name of :data:`agents.algos.ALGORITHMS`.
    model : stable_baselines3.common.base_class.BaseAlgorithm
    metadata : dict
        The ``pendubot.json`` of the file (env kwargs, policy kwargs, extra).
    path : Path
    """

    def __init__(
        self, algo: str, model: BaseAlgorithm, metadata: Mapping[str, Any], path: Path
    ) -> None:
        self.algo = algo
        self.model = model
        self.metadata = dict(metadata)
        self.path = path
        self.recurrent = ALGORITHMS[algo].actor == "recurrent"
        #: the frame stack and/or error integral the model sees (agents.policies.obs_history)
        self.history = history_of(self.metadata, path)
        space = self.metadata.get("observation_space") or {}
        self.obs_dim = int((space.get("shape") or [len(OBS_LOW)])[0])
        if self.history is not None:  # predict takes the env's raw observation
            self.obs_dim = len(OBS_LOW)
        #: The reference frequency a model that observes it (or whose law's terms or sliding
        #: feature are designed for it) is given, rad/s (None for the others): the training
        #: env's until :meth:`with_task` tells it the condition's.
        self.alpha: float | None = None
        if self.history is not None and self.history.needs_alpha:
            self.alpha = self.trained_alpha
        norm = self.metadata.get("obs_normalization")
        if norm is None:
            self._mean: FloatArray | None = None
            self._std: FloatArray | None = None
            self._clip = math.inf
        else:
            self._mean = np.asarray(norm["mean"], dtype=np.float64)
            self._std = np.sqrt(np.asarray(norm["var"], dtype=np.float64) + float(norm["epsilon"]))
            self._clip = float(norm["clip_obs"])

    def __repr__(self) -> str:
        return f"SB3Agent(algo={self.algo!r}, path='{self.path}')"

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of the env the agent was trained on (JSON form)."""
        return dict(self.metadata.get("env_kwargs", {}))

    @property
    def trained_alpha(self) -> float:
        """The reference frequency of the env the agent was trained on, rad/s."""
        return ExosystemParams(**(self.env_kwargs.get("exo") or {})).alpha

    def with_task(
        self, *, alpha: float, dt: float | None = None, tau_max: float | None = None
    ) -> SB3Agent:
        """The agent for a condition whose reference frequency is ``alpha`` rad/s: a copy told
        it if the model observes it (:mod:`agents.policies.frequency_obs`) or its law's terms
        are designed for it (:mod:`agents.policies.law_obs`), else the agent
        itself (an MLP sees only ``w``). ``dt`` and ``tau_max`` are taken for
        :func:`agents.policies.registry.make_policy`'s protocol and not used (it checks them
        with :meth:`check_compatible`)."""
        del dt, tau_max
        if self.alpha is None:
            return self
        told = copy.copy(self)
        told.alpha = float(check_frequencies(alpha, 1)[0])
        return told

    def normalize_obs(self, observation: NDArray[Any]) -> NDArray[np.float32]:
        """Apply the saved ``VecNormalize`` observation statistics (identity without them)."""
        obs = np.asarray(observation, dtype=np.float64)
        if self._mean is not None and self._std is not None:
            obs = np.clip((obs - self._mean) / self._std, -self._clip, self._clip)
        return obs.astype(np.float32)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """SB3's ``PolicyPredictor.predict`` on raw observations.

        Parameters
        ----------
        observation : array_like, shape (D,) or (N, D)
            ``(q1, q2, dq1, dq2, w1, w2)`` as the env returns it (``D`` = 6); for the inner
            model of a residual agent also the expert's action (``D`` = 7, the metadata's
            observation space; :class:`agents.policies.residual.ResidualPolicy` builds it).
        state, episode_start
            Passed through: the MLP policies are memoryless (``state`` is returned as given);
            a recurrent policy (``ppo_lstm``) returns its new LSTM state, and
            ``episode_start`` resets it row by row. A model with an observation history
            (:attr:`history`) returns its :class:`agents.policies.obs_history.HistoryState` (the
            integrals, the stacked frames): pass it back with ``episode_start``, as for an
            LSTM; ``state=None`` starts every row.
        deterministic : bool
            Mean action (True, the default for evaluation) or a sample.

        Returns
        -------
        action : ndarray, float32, shape (1,) or (N, 1), in [-1, 1]
        state : as given
        """
        obs = np.asarray(observation)
        d = self.obs_dim
        if obs.ndim not in (1, 2) or obs.shape[-1] != d:
            raise ValueError(f"observation must have shape ({d},) or (N, {d}), got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            # as the expert does: a NaN observation would otherwise give a NaN action
            raise ValueError(f"observation must be finite (no NaN or inf), got {obs!r}")
        if self.history is not None:
            action, state = history_action(
                self.model,
                self.history,
                obs.reshape(-1, d),
                state,
                episode_start,
                self.normalize_obs,
                deterministic,
                self.alpha,
            )
            return (action.reshape(-1) if obs.ndim == 1 else action), state
        x = self.normalize_obs(obs)
        if self.recurrent:
            # RecurrentPPO: the LSTM's (h, c) is the state SB3 threads through predict
            action, state = self.model.predict(
                x, state=state, episode_start=episode_start, deterministic=deterministic
            )
        elif deterministic:
            action = deterministic_action(self.model, x)
        else:
            action, _ = self.model.predict(x, episode_start=episode_start, deterministic=False)
        return np.asarray(action, dtype=np.float32), state

    def check_compatible(self, dt: float, tau_max: float | None = None) -> None:
        """Raise ``ValueError`` if the agent was trained with another ``dt`` or ``tau_max``.

        Parameters
        ----------
        dt : float
            The control period the agent will run at, s.
        tau_max : float, optional
            The torque limit, N m; ``None`` checks ``dt`` only.
        """
        kw = self.env_kwargs
        trained_dt = float(kw.get("dt", 0.01))
        if not math.isclose(trained_dt, float(dt), rel_tol=1e-9):
            raise ValueError(f"agent {self.path} was trained at dt = {trained_dt}, not {dt}")
        if tau_max is None:
            return
        trained_tau = kw.get("tau_max")
        if trained_tau is None:
            params = kw.get("params") or {}
            trained_tau = params.get("tau_max", PendubotParams().tau_max)
        if not math.isclose(float(trained_tau), float(tau_max), rel_tol=1e-9):
            raise ValueError(
                f"agent {self.path} was trained with tau_max = {trained_tau}, not {tau_max}"
            )


def _first_line(err: BaseException) -> str:
    return (str(err).strip().splitlines() or [type(err).__name__])[0]


def _sbx_timesteps(meta: Mapping[str, Any], p: Path) -> int:
    """The step count of an SBX file: ``pendubot.json``'s ``num_timesteps``, or in a file
    written before it was recorded, the ``rl_env_steps`` that ``pendubot train`` puts in its
    ``extra`` (the same number); 0 without either."""
    value = meta.get("num_timesteps")
    if value is None:
        extra = meta.get("extra")
        value = extra.get("rl_env_steps", 0) if isinstance(extra, dict) else 0
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{p}: num_timesteps must be an integer >= 0, got {value!r}")
    return value


def _load_model(algo: str, meta: Mapping[str, Any], p: Path) -> BaseAlgorithm:
    """The model of a checked file: SB3's loader with the replacements of
    :func:`_custom_objects`, or an SBX model with the states of its msgpack member
    (:func:`agents.policies.sbx_models.load_sbx`); any failure is one ``ValueError`` line."""
    spec = ALGORITHMS[algo]
    steps = _sbx_timesteps(meta, p) if spec.backend == "sbx" else 0
    try:
        if spec.backend == "sbx":
            cls = ALGOS[algo]  # first: without the sbx extra, its one line with the pip hint
            from agents.policies.sbx_models import load_sbx

            with zipfile.ZipFile(p) as archive:
                blob = archive.read(SBX_STATE_NAME)
            kwargs = policy_kwargs_from_json(meta.get("policy_kwargs", {}), "sbx")
            action_space = pendubot_env.PendubotTrackEnv().action_space
            obs_space = _observation_space(meta, p)
            return load_sbx(
                cls, spec.policy, obs_space, action_space, kwargs, blob, num_timesteps=steps
            )
        with zipfile.ZipFile(p) as archive:
            data = json.loads(archive.read("data"))
        custom = _custom_objects(algo, meta, data, p)
        model = ALGOS[algo].load(p, device="cpu", custom_objects=custom)
        # the saved keywords, as save_agent records them (the optimiser is the policy's)
        model.policy_kwargs = policy_kwargs_from_json(meta.get("policy_kwargs", {}))
        return model
    except pickle.UnpicklingError as err:  # torch.load(weights_only=True) refused a pickle
        raise ValueError(
            f"{p}: its weights hold pickled objects that are not tensors; refusing to unpickle "
            f"them ({_first_line(err)})"
        ) from None
    except ImportError:  # the missing extra's own message (agents.algos)
        raise
    except Exception as err:  # an untrusted file can break SB3's loader anywhere: one line
        raise ValueError(
            f"{p}: could not load the {algo} model: {type(err).__name__}: {_first_line(err)}"
        ) from None


def load_agent(algo: str, path: str | Path) -> SB3Agent | ResidualPolicy:
    """Load a model written by :func:`save_agent`, on CPU, checked.

    Parameters
    ----------
    algo : str
        A name of :data:`agents.algos.ALGORITHMS` (the algorithm the file must hold), or
        "auto" to take it from the metadata.
    path : str or Path
        The model zip, or a run directory holding ``model.zip``.

    Returns
    -------
    SB3Agent or ResidualPolicy
        With ``predict(obs, state=None, episode_start=None, deterministic=True)`` on raw
        observations (the saved observation normalisation is applied inside). A residual
        agent (a ``"residual"`` record in ``pendubot.json``) is a
        :class:`agents.policies.residual.ResidualPolicy`: the expert (designed for the training
        env's ``alpha``; :func:`agents.policies.registry.make_policy` rebinds it to the
        condition's) plus the loaded SB3 agent's bounded correction.

    Raises
    ------
    ValueError
        Unknown ``algo``; a truncated or corrupt file; a file without pendubot metadata; a
        model for another env id/version or with other spaces; ``algo`` different from the
        file's; pickled content the loader does not know.
    FileNotFoundError
        If the file does not exist.

    Notes
    -----
    Only load trusted files: see the module docstring.
    """
    if algo != "auto":
        algo = _check_algo(algo)
    meta = read_metadata(path)
    p = _resolve_path(path)
    file_algo = str(meta["algo"])
    if algo == "auto":
        algo = file_algo
    elif algo != file_algo:
        raise ValueError(f"{p} holds a {file_algo} model, not {algo}")
    model = _load_model(algo, meta, p)
    model.policy.set_training_mode(False)
    agent = SB3Agent(algo, model, meta, p)
    residual = meta.get("residual")
    if residual is None:
        return agent
    kw = agent.env_kwargs
    tau_max = kw.get("tau_max") or (kw.get("params") or {}).get("tau_max", PendubotParams().tau_max)
    bank = ExpertBank(float(kw.get("dt", 0.01)), float(tau_max))
    bound, gate = float(residual["bound"]), residual.get("gate")
    return ResidualPolicy(agent, bound, bank.expert(agent.trained_alpha), float(tau_max), gate)


def shipped_algorithms() -> dict[str, str]:
    """Agents shipped with the package: name -> the algorithm of its file (a name of
    :data:`agents.algos.ALGORITHMS`, as ``manifest.json`` records it); empty if none."""
    if not SHIPPED_MANIFEST.is_file():
        return {}
    manifest = json.loads(SHIPPED_MANIFEST.read_text())
    return {name: str(entry.get("algo")) for name, entry in manifest["agents"].items()}


def shipped_agents() -> dict[str, Path]:
    """Agents shipped with the package: name (e.g. ``"ppo"``, ``"bc+ppo"``) -> model path.

    Read from ``agents/shipped/manifest.json``; empty if none are shipped. Load one with
    ``load_agent("auto", path)`` (the algorithm is in the file's metadata).
    """
    if not SHIPPED_MANIFEST.is_file():
        return {}
    manifest = json.loads(SHIPPED_MANIFEST.read_text())
    return {name: SHIPPED_DIR / entry["file"] for name, entry in manifest["agents"].items()}
