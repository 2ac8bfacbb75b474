"""Learning curves: the held-out evaluations of a training run, and those of the shipped agents.

A curve is the list of records that ``pendubot train`` writes to ``eval_curve.json`` (one per
evaluation: ``env_steps``, ``wall_time``, ``rms_error_median``, ``success_rate``,
``mean_return``, ...). :func:`read_curve` reads one from a run directory.

The curves of the agents shipped in ``agents/shipped/`` (the run of each agent that
``agents/shipped/manifest.json`` names) are shipped next to them as package data,
``agents/shipped/curves.json``, with the expert's level on the same held-out starts;
:func:`shipped_curves` and :func:`expert_level` read them from the installed package
(``importlib.resources``), so they need no source checkout. ``python -m benchmarks.ship_agents``
(the agents shipped from a ``pendubot sweep``) and ``benchmarks/rl_comparison.py --ship`` (the
others, :func:`shipped_curves_document`) write their agents' curves into the file.

>>> from agents.rl.learning_curves import shipped_curves
>>> curves = shipped_curves()
>>> sorted(curves)[:2]
['bc', 'bc+dagger']
>>> c = curves["bc+dagger"]
>>> bool(c.env_steps[-1] >= c.env_steps[0])
True
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CURVES_FILE",
    "CURVES_NOTE",
    "CURVE_FIELDS",
    "LearningCurve",
    "expert_level",
    "read_curve",
    "shipped_curves",
    "shipped_curves_document",
]

#: Name of the shipped curves' file in ``agents/shipped/``.
CURVES_FILE = "curves.json"
#: The ``note`` of ``curves.json``.
CURVES_NOTE = (
    "Held-out evaluation curves of the shipped agents (the eval_curve.json of the run that "
    "manifest.json names for each: benchmarks.ship_agents from a pendubot sweep, or "
    "benchmarks/rl_comparison.py); read them with agents.rl.learning_curves.shipped_curves()."
)
#: The fields of an evaluation record that a shipped curve keeps.
CURVE_FIELDS = ("env_steps", "wall_time", "rms_error_median", "success_rate", "mean_return")


@dataclass(frozen=True)
class LearningCurve:
    """One run's held-out evaluations, in the order they were made.

    Attributes
    ----------
    name : str
        The agent or run.
    method : str or None
        The recipe (``"ppo"``, ``"bc+dagger"``, ...), if known.
    seed : int or None
    env_steps : ndarray of int, shape (K,)
        Env-steps used up to each evaluation (expert data included).
    wall_time : ndarray, shape (K,)
        Training wall time at each evaluation, s.
    rms_error_median : ndarray, shape (K,)
        Median steady-state RMS error over the held-out starts, rad (``inf`` when the median
        start fell).
    success_rate : ndarray, shape (K,)
    mean_return : ndarray, shape (K,)
    """

    name: str
    method: str | None
    seed: int | None
    env_steps: NDArray[np.int64]
    wall_time: NDArray[np.float64]
    rms_error_median: NDArray[np.float64]
    success_rate: NDArray[np.float64]
    mean_return: NDArray[np.float64]

    @classmethod
    def from_records(
        cls,
        records: Sequence[Mapping[str, Any]],
        name: str,
        *,
        method: str | None = None,
        seed: int | None = None,
    ) -> LearningCurve:
        """A curve from ``eval_curve.json``'s records (``None`` or a missing value of
        ``rms_error_median`` is ``inf``: no finite median; of the others ``nan``)."""
        if isinstance(records, (str, bytes)) or not isinstance(records, Sequence):
            raise TypeError(f"records must be a list of dicts, got {type(records).__name__}")
        if not records:
            raise ValueError(f"learning curve {name!r} has no records")
        cols: dict[str, list[float]] = {f: [] for f in CURVE_FIELDS}
        for i, r in enumerate(records):
            if not isinstance(r, Mapping) or "env_steps" not in r:
                raise ValueError(f"learning curve {name!r}: record {i} has no 'env_steps'")
            for f in CURVE_FIELDS:
                v = r.get(f)
                missing = math.inf if f == "rms_error_median" else math.nan
                cols[f].append(missing if v is None else float(v))
        steps = np.asarray(cols["env_steps"], dtype=np.int64)
        if np.any(np.diff(steps) < 0):
            raise ValueError(f"learning curve {name!r}: env_steps must not decrease")
        return cls(
            name,
            method,
            seed,
            steps,
            np.asarray(cols["wall_time"]),
            np.asarray(cols["rms_error_median"]),
            np.asarray(cols["success_rate"]),
            np.asarray(cols["mean_return"]),
        )


def read_curve(path: str | Path, name: str | None = None) -> LearningCurve:
    """The curve of a ``pendubot train`` run: ``path`` is its ``eval_curve.json`` or the run
    directory holding it (``name`` defaults to the directory's name)."""
    path = Path(path)
    if path.is_dir():
        path = path / "eval_curve.json"
    if not path.is_file():
        raise FileNotFoundError(f"no learning curve at {path}")
    try:
        records = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON: {exc}") from None
    return LearningCurve.from_records(records, name or path.parent.name)


def _document() -> dict[str, Any]:
    ref = resources.files("agents").joinpath("shipped", CURVES_FILE)
    if not ref.is_file():
        return {"agents": {}, "expert": None}
    doc: dict[str, Any] = json.loads(ref.read_text())
    return doc


def shipped_curves() -> dict[str, LearningCurve]:
    """The learning curve of each shipped agent, by its name in
    :func:`agents.policies.sb3_models.shipped_agents` (empty if none are shipped)."""
    return {
        name: LearningCurve.from_records(e["curve"], name, method=e["method"], seed=e["seed"])
        for name, e in _document()["agents"].items()
    }


def expert_level() -> float | None:
    """The expert's median steady-state RMS error on the shipped curves' held-out starts,
    rad (the level a learned policy is measured against), or ``None``."""
    expert = _document().get("expert")
    return None if expert is None else float(expert["heldout_rms_error_median"])


def shipped_curves_document(
    results: Mapping[str, Any], manifest: Mapping[str, Any]
) -> dict[str, Any]:
    """The content of ``agents/shipped/curves.json``: for each agent of ``manifest`` (the
    shipped manifest), the evaluation curve of its method and seed in ``results``
    (``benchmarks/rl_comparison.py``'s ``results.json``), and the expert's held-out level.

    Raises
    ------
    ValueError
        A shipped agent whose method and seed have no job in ``results``.
    """
    out: dict[str, Any] = {
        "note": CURVES_NOTE,
        "expert": {"heldout_rms_error_median": results["expert"]["heldout_rms_error_median"]},
        "agents": {},
    }
    for name, entry in manifest["agents"].items():
        jobs = results["methods"].get(name, {}).get("jobs", [])
        job = next((j for j in jobs if j["seed"] == entry["seed"]), None)
        if job is None:
            raise ValueError(f"shipped agent {name!r}: no job of seed {entry['seed']} in results")
        keep = [{k: r.get(k) for k in CURVE_FIELDS} for r in job["eval_curve"]]
        out["agents"][name] = {"method": name, "seed": entry["seed"], "curve": keep}
    return out
