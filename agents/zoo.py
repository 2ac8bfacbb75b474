"""The RL Zoo's hyperparameter dialect, and models trained by ``python -m rl_zoo3.train``.

The hyperparameter files ``agents/hyperparams/ALGO.yml`` are RL Zoo YAML (``rl_zoo3``'s
``hyperparams/*.yml``): one entry per env id, ``policy_kwargs`` as the Zoo's Python string
(``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``), ``normalize`` as a bool or a
``{norm_obs, norm_reward}`` mapping, ``lin_X`` schedules, ``noise_type``/``noise_std``,
``env_kwargs``. Where every value comes from is a YAML comment on its line (continued on
comment lines indented below it). The same file is read by ``pendubot train`` (here) and by
``python -m rl_zoo3.train --conf-file agents/hyperparams/ALGO.yml``.

The Zoo runs ``eval`` on ``policy_kwargs``; this module never does: :func:`policy_kwargs_from_zoo`
parses the string with :mod:`ast` and accepts only literals, ``dict(...)`` and the activation
classes ``nn.ReLU``, ``nn.Tanh``, ... (also spelled ``torch.nn.ReLU``; anything else, such as
``f(...).ReLU``, is a ``ValueError``).

:func:`zoo_run_metadata` turns the run directory that the Zoo writes
(``logs/ALGO/ENV_N/ENV.zip`` with ``ENV/args.yml``, ``ENV/config.yml`` and, with
``normalize``, ``ENV/vecnormalize.pkl``) into the metadata that
:func:`agents.policies.sb3_models.load_agent` checks, so a Zoo model loads through the same safe
loader. ``vecnormalize.pkl`` is a pickle: it is read with an unpickler that builds only
numpy arrays, dtypes and plain containers (everything else, the Zoo's gymnasium spaces
included, becomes an inert placeholder), so no code runs.
"""

from __future__ import annotations

import ast
import io
import pickle
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import yaml

__all__ = [
    "ACTIVATION_CLASSES",
    "entry_to_yaml",
    "normalize_from_zoo",
    "parse_entry",
    "policy_kwargs_from_zoo",
    "policy_kwargs_to_zoo",
    "read_hyperparams_file",
    "zoo_run_metadata",
]

#: torch.nn activation class name -> the name used in JSON (``agents.policies.sb3_models``).
ACTIVATION_CLASSES = {
    "ReLU": "relu",
    "Tanh": "tanh",
    "ELU": "elu",
    "GELU": "gelu",
    "LeakyReLU": "leaky_relu",
}
_KEY_LINE = re.compile(r"^(?P<indent> +)(?P<key>[A-Za-z_][\w-]*):(?P<rest>.*)$")


# ------------------------------------------------------------------------- policy_kwargs
def _is_nn(node: ast.AST) -> bool:
    """``nn`` or ``torch.nn``: the only modules an activation class may come from (the Zoo
    evaluates the string, so ``f(...).ReLU`` would run ``f`` there)."""
    if isinstance(node, ast.Name):
        return node.id == "nn"
    return (
        isinstance(node, ast.Attribute)
        and node.attr == "nn"
        and isinstance(node.value, ast.Name)
        and node.value.id == "torch"
    )


def _literal(node: ast.AST, where: str) -> Any:
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float | str | bool):
        return node.value
    if isinstance(node, ast.Constant) and node.value is None:
        return None
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        value = _literal(node.operand, where)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: a sign needs a number")
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.List | ast.Tuple):
        return [_literal(e, where) for e in node.elts]
    if isinstance(node, ast.Dict):
        if any(k is None for k in node.keys):
            raise ValueError(f"{where}: ** is not supported")
        pairs = zip(node.keys, node.values, strict=True)
        return {str(_literal(k, where)): _literal(v, where) for k, v in pairs if k is not None}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args or any(k.arg is None for k in node.keywords):
            raise ValueError(f"{where}: dict() takes keyword arguments only")
        return {str(k.arg): _literal(k.value, where) for k in node.keywords}
    if isinstance(node, ast.Attribute) and node.attr in ACTIVATION_CLASSES and _is_nn(node.value):
        return ACTIVATION_CLASSES[node.attr]
    raise ValueError(
        f"{where}: unsupported expression {ast.unparse(node)!r} (literals, dict(...) and "
        f"nn.{'/'.join(ACTIVATION_CLASSES)} only)"
    )


def policy_kwargs_from_zoo(value: Any) -> dict[str, Any]:
    """The Zoo's ``policy_kwargs`` (a Python string or a mapping) as plain data.

    ``activation_fn=nn.Tanh`` becomes ``"tanh"`` (the JSON form of
    :func:`agents.policies.sb3_models.policy_kwargs_to_json`); nothing is evaluated.

    Examples
    --------
    >>> policy_kwargs_from_zoo("dict(log_std_init=-1, net_arch=dict(pi=[64], vf=[64]), "
    ...                        "activation_fn=nn.Tanh)")
    {'log_std_init': -1, 'net_arch': {'pi': [64], 'vf': [64]}, 'activation_fn': 'tanh'}
    """
    if isinstance(value, Mapping):
        return dict(value)
    if not isinstance(value, str):
        raise ValueError(f"policy_kwargs must be a string or a mapping, got {value!r}")
    try:
        tree = ast.parse(value.strip(), mode="eval")
    except SyntaxError as err:
        raise ValueError(f"policy_kwargs {value!r} is not a Python expression: {err}") from None
    out = _literal(tree.body, "policy_kwargs")
    if not isinstance(out, dict):
        raise ValueError(f"policy_kwargs must be a dict(...), got {value!r}")
    return out


def _py(value: Any) -> str:
    if isinstance(value, Mapping):
        return "dict(" + ", ".join(f"{k}={_py(v)}" for k, v in value.items()) + ")"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_py(v) for v in value) + "]"
    return repr(value)


def policy_kwargs_to_zoo(policy_kwargs: Mapping[str, Any]) -> str:
    """Inverse of :func:`policy_kwargs_from_zoo`: the Zoo's ``"dict(...)"`` string."""
    names = {v: k for k, v in ACTIVATION_CLASSES.items()}
    parts = []
    for key, value in policy_kwargs.items():
        if key == "activation_fn":
            if value not in names:
                raise ValueError(f"activation_fn must be one of {sorted(names)}, got {value!r}")
            parts.append(f"activation_fn=nn.{names[value]}")
        else:
            parts.append(f"{key}={_py(value)}")
    return "dict(" + ", ".join(parts) + ")"


def normalize_from_zoo(value: Any) -> Any:
    """The Zoo's ``normalize``: a bool, a mapping, or the string of a dict literal."""
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            raise ValueError(f"normalize {value!r} is not a bool or a dict literal") from None
    return value


def parse_entry(entry: Mapping[str, Any], where: str) -> dict[str, Any]:
    """A Zoo entry as ``pendubot train`` uses it: ``policy_kwargs`` and ``normalize`` as data."""
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where} must be a mapping of hyperparameters, got {entry!r}")
    hp = dict(entry)
    if "policy_kwargs" in hp:
        hp["policy_kwargs"] = policy_kwargs_from_zoo(hp["policy_kwargs"])
    if "normalize" in hp:
        hp["normalize"] = normalize_from_zoo(hp["normalize"])
    for key in ("n_timesteps", "n_envs", "buffer_size", "learning_starts", "batch_size"):
        # the Zoo writes budgets as !!float 3e6
        if isinstance(hp.get(key), float) and float(hp[key]).is_integer():
            hp[key] = int(hp[key])
    return hp


# ------------------------------------------------------------------------------ files
def _comment_sources(text: str) -> dict[str, dict[str, str]]:
    """``{top-level key: {key: comment}}`` from the comments on each key's line, continued by
    comment lines indented deeper than the key."""
    out: dict[str, dict[str, str]] = {}
    top: str | None = None
    last: tuple[str, int] | None = None
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped:
            continue
        if not line.startswith((" ", "#")) and ":" in stripped:
            top = stripped.split(":", 1)[0].strip().strip("'\"")
            out.setdefault(top, {})
            last = None
            continue
        if stripped.startswith("#"):
            indent = len(line) - len(line.lstrip())
            if last is not None and top is not None and indent > last[1]:
                key = last[0]
                out[top][key] = (out[top].get(key, "") + " " + stripped[1:].strip()).strip()
            continue
        m = _KEY_LINE.match(line)
        if m is None or top is None:
            last = None
            continue
        indent = len(m["indent"])
        if indent != 2:
            continue
        rest = m["rest"]
        comment = rest.split(" #", 1)[1].strip() if " #" in rest else ""
        out[top][m["key"]] = comment
        last = (m["key"], indent)
    return out


def read_hyperparams_file(path: Path) -> dict[str, tuple[dict[str, Any], dict[str, str]]]:
    """Every entry of a Zoo YAML file: ``{env id: (raw entry, {key: source comment})}``.

    Raises ``FileNotFoundError`` or a one-line ``ValueError`` (not YAML, not a mapping).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"hyperparameter file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"cannot read {path}: {err}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{path} is not valid YAML: {first}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a mapping of env ids, got {type(data).__name__}")
    comments = _comment_sources(text)
    return {str(k): (v, comments.get(str(k), {})) for k, v in data.items()}


def _yaml_value(key: str, value: Any) -> str:
    if key == "policy_kwargs":
        return yaml.safe_dump(policy_kwargs_to_zoo(value), default_style='"', width=10_000).strip()
    # safe_dump, not repr: PyYAML reads 1e-05 as a string, 1.0e-05 as a float
    text = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
    return text[: -len("...")].strip() if text.endswith("...") else text


def entry_to_yaml(
    env_id: str, hp: Mapping[str, Any], sources: Mapping[str, str], header: str = ""
) -> str:
    """One Zoo YAML entry ``env_id: {hp}`` with each source as the comment of its line.

    ``hp`` is in ``pendubot train``'s form (``policy_kwargs`` a mapping); it is written in the
    Zoo's (``policy_kwargs`` a ``"dict(...)"`` string). The result reads back with
    :func:`read_hyperparams_file` to the same values and sources (tested).
    """
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []
    lines.append(f"{env_id}:")
    for key, value in hp.items():
        src = " ".join(str(sources.get(key, "")).split())
        lines.append(f"  {key}: {_yaml_value(key, value)}" + (f"  # {src}" if src else ""))
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------- Zoo run dirs
class _Inert:
    """What the restricted unpickler builds for any class it does not allow."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args

    def __setstate__(self, state: Any) -> None:
        self.state = state


class _RestrictedUnpickler(pickle.Unpickler):
    _ALLOWED: ClassVar[frozenset[tuple[str, str]]] = frozenset(
        {
            ("numpy", "ndarray"),
            ("numpy", "dtype"),
            ("numpy.core.multiarray", "_reconstruct"),
            ("numpy._core.multiarray", "_reconstruct"),
            ("numpy.core.multiarray", "scalar"),
            ("numpy._core.multiarray", "scalar"),
            ("collections", "OrderedDict"),
        }
    )

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in self._ALLOWED:
            return super().find_class(module, name)
        return _Inert


def _state(obj: Any) -> dict[str, Any]:
    if isinstance(obj, _Inert):
        state = getattr(obj, "state", None)
        return state if isinstance(state, dict) else {}
    return {}


def read_vecnormalize(path: Path) -> dict[str, Any]:
    """``norm_obs``, ``clip_obs``, ``epsilon`` and the observation mean and variance of an SB3
    ``vecnormalize.pkl``, read without running code (see the module docstring)."""
    import numpy as np

    try:
        obj = _RestrictedUnpickler(io.BytesIO(Path(path).read_bytes())).load()
    except Exception as err:  # a pickle can fail in many ways; one line says which file
        raise ValueError(f"{path}: not a readable VecNormalize pickle: {err}") from None
    state = _state(obj)
    rms = _state(state.get("obs_rms"))
    if "norm_obs" not in state:
        raise ValueError(f"{path}: not a VecNormalize pickle (no norm_obs)")
    out = {
        "norm_obs": bool(state["norm_obs"]),
        "clip_obs": float(state.get("clip_obs", 10.0)),
        "epsilon": float(state.get("epsilon", 1e-8)),
    }
    if out["norm_obs"]:
        if "mean" not in rms or "var" not in rms:
            raise ValueError(f"{path}: VecNormalize without observation statistics")
        out["mean"] = np.asarray(rms["mean"], np.float64).tolist()
        out["var"] = np.asarray(rms["var"], np.float64).tolist()
    return out


class _ZooLoader(yaml.SafeLoader):
    """SafeLoader that reads the Zoo's ``OrderedDict`` tags (``args.yml``, ``config.yml``)."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
    assert isinstance(node, yaml.SequenceNode)
    (pairs,) = loader.construct_sequence(node, deep=True)
    return {str(k): v for k, v in pairs}


_ZooLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict
)


def _read_zoo_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.load(path.read_text(), Loader=_ZooLoader)  # a SafeLoader subclass
    except (OSError, yaml.YAMLError) as err:
        raise ValueError(f"{path}: cannot read the Zoo's record: {err}") from None
    if isinstance(data, list):  # config.yml: a list of [key, value] pairs
        data = {str(k): v for k, v in data}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping, got {type(data).__name__}")
    return data


def zoo_run_metadata(model_path: Path, algo: str, env_ids: Any) -> dict[str, Any] | None:
    """The ``pendubot.json``-style metadata of a model written by ``rl_zoo3.train``, or None
    if ``model_path`` is not in a Zoo run directory.

    The Zoo saves ``DIR/ENV.zip`` (and ``DIR/best_model.zip``) with its record in
    ``DIR/ENV/``: ``args.yml`` (algorithm, env id, command-line ``env_kwargs``),
    ``config.yml`` (the hyperparameters used) and ``vecnormalize.pkl``.
    """
    run_dir = Path(model_path).parent
    records = [d for d in run_dir.iterdir() if d.is_dir() and (d / "args.yml").is_file()]
    if len(records) != 1:
        return None
    rec = records[0]
    args = _read_zoo_yaml(rec / "args.yml")
    config = _read_zoo_yaml(rec / "config.yml") if (rec / "config.yml").is_file() else {}
    env_id = str(args.get("env", rec.name))
    if env_id not in env_ids:
        raise ValueError(
            f"{model_path} is a Zoo model of env {env_id!r}; this package provides "
            f"{sorted(env_ids)}"
        )
    zoo_algo = str(args.get("algo", algo))
    env_kwargs = dict(config.get("env_kwargs") or {})
    env_kwargs.update(args.get("env_kwargs") or {})
    norm = None
    if (rec / "vecnormalize.pkl").is_file():
        vn = read_vecnormalize(rec / "vecnormalize.pkl")
        if vn["norm_obs"]:
            norm = {k: vn[k] for k in ("mean", "var", "clip_obs", "epsilon")}
    pk = config.get("policy_kwargs")
    return {
        "env_id": env_id,
        "algo": zoo_algo,
        "env_kwargs": env_kwargs,
        "policy_kwargs": policy_kwargs_from_zoo(pk) if pk is not None else {},
        "obs_normalization": norm,
        "extra": {"method": f"zoo:{zoo_algo}", "zoo_run": str(run_dir)},
    }
