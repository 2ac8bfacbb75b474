"""Ship one agent per algorithm from a ``pendubot sweep`` grid: the final model of its median seed.

::

    python -m benchmarks.ship_agents --sweep DIR [--algos A,B] [--allow-incomplete A]
                                      [--dest DIR] [--dry-run]

For each algorithm of ``--algos`` (default: every algorithm of the grid, ``DIR/sweep.json``)
the seeds' **final** models (``DIR/ALGO/sSEED/model.zip``, never ``best_model.zip``) are
ranked by :func:`rank_key` and the **median** seed's is copied to ``agents/shipped/`` (or
``--dest``) as ``ALGO.zip`` (:func:`ship_file`), with its entry in ``manifest.json`` and its
learning curve in ``curves.json`` (:mod:`agents.rl.learning_curves`). ``--dry-run`` prints the
rankings and what would be written, and writes nothing.

The rule, and why:

* **The final model**, not the best checkpoint: ``best_model.zip`` is the checkpoint of the
  evaluation that scored best on the run's 8 held-out starts, a maximum picked on noise; the final
  model is what the algorithm delivers at its budget, the model that ``pendubot sweep
  --report`` scores as ``final``.
* **Ranked on the benchmark suite's "all" category** (``result.json``'s ``suite.final.all``:
  every episode of the suite of ``pendubot compare``, nominal, reference variations and
  perturbed plants pooled): its **success rate**, higher first; ties by its **median
  steady-state RMS error**, lower first (none, no steady state: last); then the lower seed,
  so that the ranking is a function of the results. The nominal category alone does not
  rank: the seeds that track its few episodes all score 1.
* **The median seed**: rank ``ceil(n / 2)`` of the ``n`` seeds ranked best first, the 3rd of
  5; of an even count the better of the two middle seeds (the 2nd of 4, the 1st of 2). A
  shipped agent is then what a run of the algorithm typically gives, not the luckiest seed.
* **Complete grids only**: an algorithm with a seed that is not complete (failed, running,
  not started) is refused with one line, and nothing is written, unless it is named in
  ``--allow-incomplete`` (and in ``--algos``): it is then ranked over its complete seeds and
  its entry says which seeds were missing.

Each shipped model is the run's ``model.zip`` byte for byte: its ``pendubot.json`` carries the
``VecNormalize`` observation statistics if the training normalised observations (the
``vecnormalize.pkl`` beside it is for resuming training with SB3 and is not shipped; see
:mod:`agents.policies.sb3_models`). Its manifest entry (:func:`manifest_entry`) records the
sweep directory, the seed, ``model.zip``, the ranking criterion, every seed's score, the suite
metrics of ``result.json``, env-steps, wall time, hyperparameters and versions, under the
``"sweep"`` record that marks the entries of this command.

The manifest's other entries are kept as they are: those of ``benchmarks.rl_comparison
--ship`` (the methods the sweep does not train: BC, BC + DAgger, BC + PPO, residual), which
has no ``"sweep"`` record. Shipping an SBX algorithm (``sbx_sac``) retires the entry of its SB3
twin (``sac``) if that entry is not a sweep's: the SB3 SAC and TD3 agents of the comparison
(50 000 env-steps, one seed's best checkpoint) are replaced by the sweep's off-policy agents
(:func:`retired_entries`).

Writes are atomic (:func:`write_shipped`): every file is written and checked (each model
loaded through :func:`agents.policies.sb3_models.load_agent` and asked for an action) as a
temporary file first, and renamed onto its target only when all are; the manifest is renamed
last. Bad input (no such directory, an algorithm outside the grid, an incomplete grid, a
result without suite scores, a model that does not load) is one line and exit code 2, before
anything is written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import shutil
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.outputs import UsageError, atomic_path, dumps_json
from agents.rl.learning_curves import CURVE_FIELDS, CURVES_FILE, CURVES_NOTE
from agents.rl.sweep import GRID_FILE, grid_jobs, parse_list, read_results
from benchmarks.provenance import ROOT

__all__ = [
    "CATEGORY",
    "CRITERION",
    "MANIFEST_FILE",
    "MANIFEST_NOTE",
    "MEDIAN_RULE",
    "SWEEP_RECORD",
    "SeedScore",
    "Selection",
    "heldout_expert_level",
    "main",
    "manifest_entry",
    "rank_key",
    "ranking_table",
    "read_shipped",
    "retired_entries",
    "select",
    "ship",
    "ship_file",
    "write_shipped",
]

PROG = "python -m benchmarks.ship_agents"
#: The shipped agents' directory of this checkout, and its manifest's name.
SHIPPED = ROOT / "agents" / "shipped"
MANIFEST_FILE = "manifest.json"
#: The key of a manifest entry that marks it as shipped from a sweep by this command.
SWEEP_RECORD = "sweep"
#: The category of the benchmark suite the seeds are ranked on.
CATEGORY = "all"
CRITERION = (
    "the final model's (model.zip) benchmark-suite scores, category 'all' (result.json "
    "suite.final.all): success rate, higher first; ties by its median steady-state RMS error, "
    "lower first (none, no steady state: last); then the lower seed"
)
MEDIAN_RULE = (
    "rank ceil(n/2) of the n seeds ranked best first: the 3rd of 5; of an even count the "
    "better of the two middle seeds (the 2nd of 4)"
)
#: The ``note`` of ``manifest.json``: which entries come from which command.
MANIFEST_NOTE = (
    "One agent per algorithm or method. An entry with a 'sweep' record was shipped from a "
    "pendubot sweep grid by python -m benchmarks.ship_agents: the final model (model.zip) of "
    "the median seed of the algorithm's grid, the seeds ranked on the benchmark suite's 'all' "
    "category (success rate, higher first; ties by its median steady-state RMS error, lower "
    "first); the record holds the sweep directory, the seed, every seed's score and the "
    "command. An entry without one was shipped by the top-level 'command' "
    "(benchmarks.rl_comparison --ship): the best of its seeds by the suite's nominal success "
    "rate, then its nominal RMS error, on the checkpoint its 'checkpoint' names; it ships the "
    "methods the sweep does not train (bc, bc+dagger, bc+ppo, residual). Metrics: "
    "agents.evaluation.suite.default_suite (the version in each entry) through "
    "agents.evaluation.evaluate.run_suite."
)


def ship_file(method: str) -> str:
    """The file name of a method's shipped agent: ``bc+dagger`` -> ``bc_dagger.zip``,
    ``ppo-1M`` -> ``ppo_1m.zip`` (:func:`agents.policies.registry.make_policy` also finds an agent
    by it)."""
    return method.replace("+", "_").replace("-", "_").lower() + ".zip"


# ------------------------------------------------------------------------------ the ranking
@dataclass(frozen=True)
class SeedScore:
    """One seed's score in the ranking (:data:`CRITERION`) and its ``result.json``."""

    seed: int
    success_rate: float
    rms_error_median: float  # inf: no steady state
    result: Mapping[str, Any]

    def record(self) -> dict[str, Any]:
        """The score as the manifest records it (``rms_error_median`` None: none)."""
        rms = self.rms_error_median
        return {
            "seed": self.seed,
            "success_rate": self.success_rate,
            "rms_error_median": rms if math.isfinite(rms) else None,
        }


def rank_key(score: SeedScore) -> tuple[float, float, int]:
    """The sort key of :data:`CRITERION`, ascending = better first."""
    return (-score.success_rate, score.rms_error_median, score.seed)


@dataclass(frozen=True)
class Selection:
    """One algorithm of the grid: its seeds, those not complete (``"s2: failed"``), the
    ranking of the complete ones (best first) and the median seed (:attr:`chosen`)."""

    algo: str
    seeds: tuple[int, ...]
    missing: tuple[str, ...]
    ranking: tuple[SeedScore, ...]

    @property
    def rank(self) -> int:
        """The 1-based rank of the shipped seed (:data:`MEDIAN_RULE`)."""
        return (len(self.ranking) + 1) // 2

    @property
    def chosen(self) -> SeedScore:
        return self.ranking[self.rank - 1]


def read_grid(sweep_dir: Path) -> dict[str, Any]:
    """``DIR/sweep.json``, checked (one-line :class:`~agents.outputs.UsageError`)."""
    if not sweep_dir.is_dir():
        raise UsageError(f"--sweep {sweep_dir}: no such directory")
    try:
        grid = json.loads((sweep_dir / GRID_FILE).read_text())
    except FileNotFoundError:
        raise UsageError(f"--sweep {sweep_dir}: no {GRID_FILE}, not a sweep directory") from None
    except (OSError, ValueError) as err:
        raise UsageError(f"--sweep {sweep_dir}: unreadable {GRID_FILE}: {err}") from None
    if not isinstance(grid, dict) or not grid_jobs(grid):
        raise UsageError(f"--sweep {sweep_dir}: {GRID_FILE} lists no jobs")
    suite = (grid.get("eval") or {}).get("suite", "default")
    if suite != "default":
        raise UsageError(
            f"--sweep {sweep_dir}: its jobs were scored on the {suite!r} suite; shipped agents "
            "are ranked on the default suite (pendubot compare's)"
        )
    return grid


def _not_complete(res: Mapping[str, Any] | None) -> str | None:
    """Why the job whose ``result.json`` is ``res`` (None: none) is not complete (None if it
    is). A complete job is ranked by its ``result.json`` alone: only the seed that is shipped
    needs its ``model.zip`` (:func:`_select_one`), so a grid whose other run directories kept
    only their committed results still ships."""
    if res is None:
        return "running or not started (no result.json)"
    if res.get("status") != "complete":
        error = str(res.get("error") or "").splitlines()[:1]
        return str(res.get("status")) + (f" ({error[0]})" if error else "")
    return None


def seed_score(algo: str, seed: int, result: Mapping[str, Any]) -> SeedScore:
    """The score of one complete job (:data:`CRITERION`); a result without it is a
    :class:`~agents.outputs.UsageError`."""
    suite = result.get("suite")
    final = suite.get("final") if isinstance(suite, Mapping) else None
    rec = final.get(CATEGORY) if isinstance(final, Mapping) else None
    if not isinstance(rec, Mapping) or "success_rate" not in rec:
        raise UsageError(
            f"{algo} s{seed}: result.json has no benchmark-suite score of its final model "
            f"(suite.final.{CATEGORY}); cannot rank it"
        )
    success = float(rec["success_rate"])
    rms = rec.get("rms_error_median")
    rms = math.inf if rms is None else float(rms)
    if not 0.0 <= success <= 1.0 or math.isnan(rms):
        raise UsageError(f"{algo} s{seed}: suite.final.{CATEGORY} is not a valid score: {rec}")
    return SeedScore(seed, success, rms, result)


def _select_one(sweep_dir: Path, algo: str, seeds: Sequence[int], partial: bool) -> Selection:
    missing = []
    scores = []
    for seed in seeds:
        result = read_results(sweep_dir / algo / f"s{seed}")
        why = _not_complete(result)
        if why is not None:
            missing.append(f"s{seed}: {why}")
            continue
        assert result is not None
        scores.append(seed_score(algo, seed, result))
    if missing and not partial:
        raise UsageError(
            f"{algo}: {len(missing)} of {len(seeds)} seeds not complete ({'; '.join(missing)}); "
            f"not shipping from a partial grid (--algos {algo} --allow-incomplete {algo} ranks "
            "its complete seeds)"
        )
    if not scores:
        raise UsageError(f"{algo}: no complete seed ({'; '.join(missing)})")
    digests = sorted({str(s.result.get("grid")) for s in scores})
    if len(digests) > 1:
        raise UsageError(f"{algo}: its results are of different grids ({', '.join(digests)})")
    versions = sorted({str(s.result["suite"].get("suite")) for s in scores})
    if len(versions) > 1:
        raise UsageError(f"{algo}: its results were scored on suite versions {versions}")
    ranking = tuple(sorted(scores, key=rank_key))
    sel = Selection(algo, tuple(int(s) for s in seeds), tuple(missing), ranking)
    model = sweep_dir / algo / f"s{sel.chosen.seed}" / "model.zip"
    if not model.is_file():
        raise UsageError(
            f"{algo}: the median seed s{sel.chosen.seed} (rank {sel.rank} of {len(ranking)}) "
            f"has no model.zip in {model.parent}: ship on the machine that ran it, or run that "
            "seed again"
        )
    return sel


def select(
    sweep_dir: str | Path,
    algos: Sequence[str] | None = None,
    allow_incomplete: Sequence[str] = (),
) -> list[Selection]:
    """The selection of each algorithm of ``algos`` (default: every algorithm of the grid).

    Raises
    ------
    UsageError
        No such directory or no ``sweep.json``; an algorithm outside the grid; an
        ``allow_incomplete`` algorithm not named in ``algos``; an algorithm with a seed that
        is not complete (unless in ``allow_incomplete``); a complete result without
        benchmark-suite scores, or results of different grids or suite versions.
    """
    sweep_dir = Path(sweep_dir)
    grid = read_grid(sweep_dir)
    jobs = grid_jobs(grid)
    if allow_incomplete and algos is None:
        raise UsageError("--allow-incomplete needs its algorithms named in --algos too")
    named = list(jobs) if algos is None else list(algos)
    unknown = [a for a in named if a not in jobs]
    if unknown:
        raise UsageError(
            f"--algos {','.join(unknown)}: not in the grid of {sweep_dir} "
            f"(its algorithms: {', '.join(jobs)})"
        )
    stray = [a for a in allow_incomplete if a not in named]
    if stray:
        raise UsageError(f"--allow-incomplete {','.join(stray)}: name it in --algos too")
    return [_select_one(sweep_dir, a, jobs[a], a in allow_incomplete) for a in named]


def _cell(value: Any, spec: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "none"
    return format(value, spec)


def ranking_table(sel: Selection) -> str:
    """The ranking of one algorithm as a Markdown table, with a heading line."""
    n, done = len(sel.seeds), len(sel.ranking)
    head = (
        f"{sel.algo}: {done} of {n} seeds complete; final models (model.zip) ranked by the "
        f"suite's '{CATEGORY}' success rate, then its median RMS; shipped: rank {sel.rank} of "
        f"{done}, seed {sel.chosen.seed}"
        + (f" (not complete: {'; '.join(sel.missing)})" if sel.missing else "")
    )
    cols = ["rank", "seed", f"{CATEGORY} success", f"{CATEGORY} median RMS (rad)"]
    cols += ["nominal success", "reference success", "plant success", "env-steps", "wall (s)", ""]
    lines = [head, "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for i, s in enumerate(sel.ranking, start=1):
        final = s.result["suite"]["final"]
        cats = [_cell((final.get(c) or {}).get("success_rate"), ".3f") for c in _CATEGORIES]
        row = [str(i), str(s.seed), f"{s.success_rate:.3f}", _cell(s.rms_error_median, ".3g")]
        row += cats + [_cell(s.result.get("env_steps"), ",d")]
        row += [_cell(s.result.get("wall_time"), ".0f"), "**shipped**" if i == sel.rank else ""]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


_CATEGORIES = ("nominal", "reference", "plant")


# ------------------------------------------------------------------------------ the manifest
def _shown(path: Path) -> str:
    """``path`` relative to the repository if inside it, else absolute."""
    p = path.resolve()
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)


def _shipping_versions() -> dict[str, str]:
    """The versions of the libraries that load the shipped model here, now."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("pendubot", "stable-baselines3", "torch", "numpy", "sbx-rl", "jax", "flax"):
        with contextlib.suppress(PackageNotFoundError):
            out[name] = version(name)
    return out


def manifest_entry(
    sel: Selection, sweep_dir: Path, grid: Mapping[str, Any], command: str
) -> dict[str, Any]:
    """The manifest entry of ``sel``'s shipped seed: the fields of every entry (file, algo,
    env id, checkpoint, seed, env-steps, wall time, suite version and metrics,
    hyperparameters, versions) and the ``"sweep"`` record of how it was chosen."""
    res = sel.chosen.result
    suite = res["suite"]
    return {
        "file": ship_file(sel.algo),
        "algo": sel.algo,
        "env_id": grid.get("env_id"),
        "checkpoint": "model.zip",
        "seed": sel.chosen.seed,
        "env_steps": res.get("env_steps"),
        "rl_env_steps": res.get("rl_env_steps"),
        "expert_env_steps": res.get("expert_env_steps"),
        "train_wall_time_s": round(float(res.get("wall_time", math.nan)), 1),
        "suite_version": suite.get("suite"),
        "metrics": suite["final"],
        "hyperparams": res.get("hyperparameters"),
        "bc_config": None,
        "versions": res.get("versions"),
        "shipped_with": _shipping_versions(),
        SWEEP_RECORD: {
            "dir": _shown(sweep_dir),
            "run": f"{sel.algo}/s{sel.chosen.seed}",
            "grid": res.get("grid"),
            "budget": grid.get("budget"),
            "eval": grid.get("eval"),
            "seeds": list(sel.seeds),
            "not_complete": list(sel.missing),
            "criterion": CRITERION,
            "median": MEDIAN_RULE,
            "rank": sel.rank,
            "ranking": [s.record() for s in sel.ranking],
            "job_wall_time_s": round(float(res.get("job_wall_time", math.nan)), 1),
            "command": command,
        },
    }


def _read_json(path: Path, default: dict[str, Any]) -> dict[str, Any]:
    if not path.is_file():
        return default
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise UsageError(f"{path}: unreadable ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("agents"), dict):
        raise UsageError(f"{path}: not a shipped-agents file (no 'agents' mapping)")
    return data


def read_shipped(dest: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``dest``'s ``manifest.json`` and ``curves.json`` (empty documents if absent)."""
    manifest = _read_json(dest / MANIFEST_FILE, {"agents": {}})
    curves = _read_json(dest / CURVES_FILE, {"expert": None, "agents": {}})
    return manifest, curves


def retired_entries(manifest: Mapping[str, Any], algos: Sequence[str]) -> list[str]:
    """The entries that shipping ``algos`` retires: the SB3 twin (``sac``) of an SBX
    algorithm (``sbx_sac``), if its entry is not a sweep's."""
    agents = manifest.get("agents", {})
    twins = [a.removeprefix("sbx_") for a in algos if a.startswith("sbx_")]
    return [t for t in twins if t in agents and SWEEP_RECORD not in agents[t] and t not in algos]


def _new_manifest(
    old: Mapping[str, Any], entries: Mapping[str, dict[str, Any]], retired: Sequence[str]
) -> dict[str, Any]:
    """``old`` with ``entries`` in place (new names appended) and ``retired`` dropped."""
    agents = {k: v for k, v in old.get("agents", {}).items() if k not in retired}
    agents.update(entries)  # a replaced entry keeps its place
    out = {k: v for k, v in old.items() if k != "agents"}
    out["note"] = MANIFEST_NOTE
    out.setdefault("env_id", next(iter(entries.values()))["env_id"] if entries else None)
    out["agents"] = agents
    return out


def _new_curves(
    old: Mapping[str, Any], sels: Sequence[Selection], names: Sequence[str], level: float | None
) -> dict[str, Any]:
    """``old`` curves with those of ``sels`` (from their results) in manifest order."""
    ours = {
        s.algo: {
            "method": s.algo,
            "seed": s.chosen.seed,
            "curve": [{k: r.get(k) for k in CURVE_FIELDS} for r in s.chosen.result["curve"]],
        }
        for s in sels
    }
    agents = {n: ours.get(n, old.get("agents", {}).get(n)) for n in names}
    expert = {"heldout_rms_error_median": level} if level is not None else old.get("expert")
    return {"note": CURVES_NOTE, "expert": expert, "agents": {k: v for k, v in agents.items() if v}}


def heldout_expert_level(grid: Mapping[str, Any]) -> float:
    """The expert's median steady-state RMS error on the grid's held-out evaluation starts
    (those of ``pendubot train``'s evaluation: ``eval.episodes`` starts, ``eval.duration`` s),
    rad: the level ``curves.json`` draws the agents' curves against. The expert is
    :func:`agents.rl.imitation.make_bc_expert`'s with ``bc.yml``'s settings, as in
    ``benchmarks.rl_comparison``."""
    from agents.rl.callbacks import eval_starts, evaluate_starts
    from agents.rl.config import load_bc_config
    from agents.rl.imitation import make_bc_expert
    from pendubot_env import ENV_KWARGS

    ev = grid.get("eval") or {}
    kwargs = {**ENV_KWARGS[str(grid["env_id"])], "episode_duration": float(ev.get("duration", 30))}
    x0, w0 = eval_starts(int(ev.get("episodes", 8)), kwargs)
    expert = make_bc_expert(load_bc_config({}), dt=0.01, tau_max=4.0)
    return float(evaluate_starts(expert, x0, w0, kwargs)["rms_error_median"])


def _check_level(curves: Mapping[str, Any], keep: Sequence[str], level: float) -> None:
    """The curves kept (``keep``) were drawn against the same expert level as ``level``
    (else the sweep's held-out starts are not theirs: one level cannot serve both)."""
    old = (curves.get("expert") or {}).get("heldout_rms_error_median")
    if old is None or not keep:
        return
    if not math.isclose(float(old), level, rel_tol=1e-6):
        raise UsageError(
            f"the expert's held-out level on the sweep's starts, {level:.6g} rad, is not that of "
            f"the curves kept in {CURVES_FILE} ({float(old):.6g} rad, {', '.join(keep)}): "
            "their held-out starts differ"
        )


# ------------------------------------------------------------------------------ the writing
def _check_model(path: Path, algo: str, seed: int, hyperparams: Mapping[str, Any]) -> None:
    """The model file at ``path`` is ``algo``'s, carries the observation statistics its
    hyperparameters imply, loads through the registry's loader and acts (finite, in [-1, 1]).
    A problem is a one-line :class:`~agents.outputs.UsageError`."""
    from agents.policies.sb3_models import load_agent, read_metadata

    try:
        meta = read_metadata(path)
        if meta.get("algo") != algo:
            raise ValueError(f"holds a {meta.get('algo')} model, not {algo}")
        norm = hyperparams.get("normalize")
        wants = bool(norm.get("norm_obs", True)) if isinstance(norm, dict) else bool(norm)
        if wants and meta.get("obs_normalization") is None:
            raise ValueError("was trained on normalised observations but carries no statistics")
        agent = load_agent(algo, path)
        obs = np.array([[np.pi / 2, 0.0, 0.0, 0.0, 0.0, 1.0]], dtype=np.float32)
        action = np.asarray(agent.predict(obs, deterministic=True)[0])
        if action.shape != (1, 1) or not np.all(np.isfinite(action) & (np.abs(action) <= 1)):
            raise ValueError(f"acts {action!r} on the upright observation")
    except (ValueError, TypeError, FileNotFoundError, ImportError) as err:
        raise UsageError(f"{algo} s{seed} model.zip: {str(err).splitlines()[0]}") from None


def write_shipped(
    dest: Path,
    manifest: Mapping[str, Any],
    curves: Mapping[str, Any],
    copies: Mapping[str, Path],
    *,
    check: Callable[[str, Path], None] | None = None,
    remove: Sequence[str] = (),
) -> None:
    """Write ``dest``'s agents atomically: ``copies`` (file name -> source), ``curves.json``
    and ``manifest.json``, each to a temporary file first (:func:`agents.outputs.atomic_path`),
    ``check(name, temporary)`` run on every copied model; renamed onto the targets only when
    all are written and checked, the manifest last. Then the files ``remove`` are deleted.
    If anything raises before the renames, ``dest`` is as it was."""
    with contextlib.ExitStack() as stack:  # exits in reverse: the models first, manifest last
        tmp_manifest = stack.enter_context(atomic_path(dest / MANIFEST_FILE))
        tmp_curves = stack.enter_context(atomic_path(dest / CURVES_FILE))
        for name, src in copies.items():
            tmp = stack.enter_context(atomic_path(dest / name))
            shutil.copyfile(src, tmp)
            if check is not None:
                check(name, tmp)
        tmp_curves.write_text(dumps_json(curves, indent=1) + "\n")
        tmp_manifest.write_text(dumps_json(manifest, indent=1) + "\n")
    kept = {str(e.get("file")) for e in manifest.get("agents", {}).values()}
    for name in remove:
        if name not in kept:
            (dest / name).unlink(missing_ok=True)


def ship(
    sels: Sequence[Selection],
    sweep_dir: str | Path,
    dest: str | Path = SHIPPED,
    *,
    command: str,
    expert_level: float | None = None,
) -> dict[str, Any]:
    """Ship the chosen seed of each selection into ``dest``; return the new manifest.

    ``expert_level``: the expert's held-out level for ``curves.json`` (default: measured on
    the grid's starts, :func:`heldout_expert_level`, a few seconds). See the module docstring
    for what is written and kept; a problem is a :class:`~agents.outputs.UsageError` before
    anything is written.
    """
    sweep_dir, dest = Path(sweep_dir), Path(dest)
    if not dest.is_dir():
        raise UsageError(f"--dest {dest}: no such directory")
    grid = read_grid(sweep_dir)
    old, old_curves = read_shipped(dest)
    env_id = old.get("env_id")
    if old.get("agents") and env_id not in (None, grid.get("env_id")):
        raise UsageError(f"{dest} holds {env_id} agents; the sweep is on {grid.get('env_id')}")
    algos = [s.algo for s in sels]
    retired = retired_entries(old, algos)
    entries = {s.algo: manifest_entry(s, sweep_dir, grid, command) for s in sels}
    manifest = _new_manifest(old, entries, retired)
    kept = [n for n in manifest["agents"] if n not in entries and n in old_curves["agents"]]
    level = heldout_expert_level(grid) if expert_level is None else float(expert_level)
    _check_level(old_curves, kept, level)
    curves = _new_curves(old_curves, sels, list(manifest["agents"]), level)
    runs = {s.algo: sweep_dir / s.algo / f"s{s.chosen.seed}" for s in sels}
    by_file = {ship_file(s.algo): s for s in sels}

    def check(name: str, tmp: Path) -> None:
        s = by_file[name]
        _check_model(tmp, s.algo, s.chosen.seed, s.chosen.result.get("hyperparameters") or {})

    copies = {ship_file(a): runs[a] / "model.zip" for a in algos}
    remove = [str(old["agents"][r].get("file")) for r in retired]
    write_shipped(dest, manifest, curves, copies, check=check, remove=remove)
    return manifest


# ------------------------------------------------------------------------------ the command
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("--sweep", type=Path, required=True, help="a pendubot sweep directory")
    parser.add_argument(
        "--algos", default=None, help="comma-separated algorithms (default: the grid's)"
    )
    parser.add_argument(
        "--allow-incomplete",
        default=None,
        dest="allow_incomplete",
        metavar="ALGOS",
        help="comma-separated algorithms of --algos to ship from their complete seeds",
    )
    parser.add_argument(
        "--dest", type=Path, default=SHIPPED, help="the shipped agents' directory (agents/shipped)"
    )
    parser.add_argument(
        "--dry-run", action="store_true", dest="dry_run", help="print the rankings; write nothing"
    )
    return parser


def _command(args: argparse.Namespace, algos: Sequence[str], allow: Sequence[str]) -> str:
    out = f"{PROG} --sweep {_shown(args.sweep)} --algos {','.join(algos)}"
    if allow:
        out += f" --allow-incomplete {','.join(allow)}"
    if args.dest.resolve() != SHIPPED.resolve():
        out += f" --dest {_shown(args.dest)}"
    return out


def _plan(sels: Sequence[Selection], dest: Path, dry_run: bool) -> list[str]:
    """What shipping ``sels`` into ``dest`` does (``dry_run``: would do), one line each."""
    ship, retire = ("would ship", "would retire") if dry_run else ("shipping", "retiring")
    old, _ = read_shipped(dest) if dest.is_dir() else ({"agents": {}}, {})
    lines = []
    for s in sels:
        prev = old["agents"].get(s.algo)
        was = "new entry"
        if prev is not None:
            by = "a sweep" if SWEEP_RECORD in prev else "benchmarks.rl_comparison"
            was = f"replaces the entry of {by} (seed {prev.get('seed')}, {prev.get('checkpoint')})"
        lines.append(
            f"{ship} {s.algo}: seed {s.chosen.seed} (rank {s.rank} of {len(s.ranking)}), "
            f"model.zip -> {_shown(dest / ship_file(s.algo))}; {was}"
        )
    for r in retired_entries(old, [s.algo for s in sels]):
        lines.append(f"{retire} {r} ({old['agents'][r].get('file')}): replaced by sbx_{r}")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        algos = None if args.algos is None else list(parse_list(args.algos.lower(), "--algos"))
        allow = []
        if args.allow_incomplete is not None:
            allow = list(parse_list(args.allow_incomplete.lower(), "--allow-incomplete"))
        sels = select(args.sweep, algos, allow)
        for s in sels:
            print(ranking_table(s) + "\n")
        print("\n".join(_plan(sels, args.dest, args.dry_run)))
        if args.dry_run:  # the models are checked all the same: a bad one is found now
            for s in sels:
                hp = s.chosen.result.get("hyperparameters") or {}
                run = args.sweep / s.algo / f"s{s.chosen.seed}"
                _check_model(run / "model.zip", s.algo, s.chosen.seed, hp)
            return 0
        command = _command(args, [s.algo for s in sels], allow)
        ship(sels, args.sweep, args.dest, command=command)
    except UsageError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    print(f"shipped {', '.join(s.algo for s in sels)} to {_shown(args.dest)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
