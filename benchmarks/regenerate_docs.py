"""Regenerate the measured tables of the docs from the code, so that they cannot drift.

A generated table stands between two markers in a Markdown file::

    <!-- BEGIN GENERATED expert-reproduce: python benchmarks/regenerate_docs.py -->
    | ... the table ... |
    <!-- END GENERATED expert-reproduce -->

This script recomputes every table it knows and rewrites what stands between its markers;
the prose around them is left alone. Two kinds:

* :data:`TABLES`, cheap and deterministic (the manifold and gains, the paper's scenario
  through the expert, the RK4 substeps' accuracy, the reward's returns on prescribed
  trajectories; seconds each): recomputed on every run, so ``--check`` can run in CI; it
  exits 1, naming the stale tables, when a file differs.
* :data:`SLOW_TABLES`, measured in minutes to an hour (``pendubot compare``, the robustness
  sweep, the RL comparison, the region-of-attraction study, the speed benchmarks, the
  notebooks' run times, the RL runs of ``docs/rl.md``): rendered from a results file
  committed under ``benchmarks/results/`` that holds the data with the date, the commit and
  the command that measured it. The block's first line states them
  (``*Measured DATE at commit C by `CMD`.*``). ``--slow`` re-measures them (and rewrites the
  results files); any other run re-renders them from the committed files, and ``--check``
  checks that each block is the rendering of its file and that its provenance line is
  well-formed, without measuring anything. A table whose results were never measured (the
  RL runs: an hour each) is one line, ``*Not yet regenerated: `python
  benchmarks/regenerate_docs.py --slow --only NAME` measures it (COST).*``, and no numbers.

    python benchmarks/regenerate_docs.py                 # rewrite the tables
    python benchmarks/regenerate_docs.py --check         # exit 1 if one is stale
    python benchmarks/regenerate_docs.py --only expert-discretisation --root DIR
    taskset -c 1 python benchmarks/regenerate_docs.py --slow --only roa-limits   # ~15 min
    taskset -c 1 python benchmarks/regenerate_docs.py --slow --only readme-compare \
        --only readme-robustness                          # compare + robustness, ~4 min
    taskset -c 0 python benchmarks/regenerate_docs.py --slow --only performance-vector \
        --only performance-step-profile --only performance-cold-start  # the speed, ~4 min
    taskset -c 1 python benchmarks/regenerate_docs.py --slow --only rl-v2-prototypes  # ~1 h

``--slow`` without ``--only`` re-measures everything (several hours: the RL comparison and
the RL runs of ``docs/rl.md``).
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _metrics_cells(m: dict[str, float]) -> str:
    return (
        f"{m['rms_error']:.3e} | {m['max_error']:.3e} | {m['reaching_time']:.3f} | "
        f"{m['max_torque']:.3f}"
    )


def expert_reproduce() -> str:
    """``pendubot reproduce`` for each combination: through ``gym.make`` and ``predict``."""
    import gymnasium as gym

    import pendubot_env  # noqa: F401
    from agents.evaluation.paper import PAPER_EXO_STATE, PAPER_STATE, rollout_env, tracking_metrics
    from agents.policies.classical import make_expert
    from pendubot_env.params import ExosystemParams

    combos = [
        (dt, manifold, gains, "explicit")
        for dt in (0.001, 0.01)
        for manifold in ("paper", "constraint", "computed")
        for gains in ("paper", "computed")
    ]
    combos += [(0.01, "paper", "paper", "implicit"), (0.01, "computed", "paper", "implicit")]
    lines = [
        "| dt (s) | manifold | gains | discretisation | RMS e (rad) | max e (rad) | reaching (s) "
        "| max abs tau (N m) | q1 min / max (deg) | torque TV/s (N m/s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for dt, manifold, gains, disc in combos:
        env = gym.make("PendubotTrack-v0", dt=dt, exo=ExosystemParams(alpha=0.3, amplitude=1.0))
        expert = make_expert(env, manifold=manifold, gains=gains, discretisation=disc)
        tr = rollout_env(env, expert, state=PAPER_STATE, exo_state=PAPER_EXO_STATE)
        env.close()
        m = tracking_metrics(tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"])
        lines.append(
            f"| {dt:g} | {manifold} | {gains} | {disc} | {_metrics_cells(m)} | "
            f"{m['q1_min_deg']:.1f} / {m['q1_max_deg']:.1f} | {m['torque_tv_per_s']:.2f} |"
        )
    return "\n".join(lines)


def expert_discretisation() -> str:
    """``benchmarks/bench_discretisation.py``'s table: the paper's manifold and gains."""
    from agents.evaluation.paper import (
        PAPER_EXO_STATE,
        PAPER_STATE,
        simulate_closed_loop,
        tracking_metrics,
    )
    from controllers.policy import SuperTwistingExpert

    lines = [
        "| dt (s) | law | discret. | RMS e (rad) | max e (rad) | reach (s) | max abs tau (N m) "
        "| TV/s (N m/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    variants = (
        ("super-twisting", "explicit", "super_twisting"),
        ("super-twisting", "implicit", "super_twisting"),
        ("first order (K = -3)", "-", "first_order"),
    )
    for dt in (0.001, 0.002, 0.005, 0.01, 0.02):
        for name, disc, law in variants:
            expert = SuperTwistingExpert(
                manifold="paper", gains="paper", dt=dt,
                discretisation="explicit" if disc == "-" else disc, law=law,
            )  # fmt: skip
            tr = simulate_closed_loop(expert, PAPER_STATE, PAPER_EXO_STATE, 30.0)
            m = tracking_metrics(tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"])
            lines.append(
                f"| {dt:g} | {name} | {disc} | {_metrics_cells(m)} | {m['torque_tv_per_s']:.3f} |"
            )
    return "\n".join(lines)


def expert_discretisation_computed() -> str:
    """``bench_discretisation.py --manifold computed --no-first-order``: both schemes."""
    from agents.evaluation.paper import (
        PAPER_EXO_STATE,
        PAPER_STATE,
        simulate_closed_loop,
        tracking_metrics,
    )
    from controllers.policy import SuperTwistingExpert

    lines = [
        "| dt (s) | explicit RMS e | implicit RMS e | explicit TV/s | implicit TV/s |",
        "|---|---|---|---|---|",
    ]
    for dt in (0.001, 0.002, 0.005, 0.01, 0.02):
        m = {}
        for disc in ("explicit", "implicit"):
            expert = SuperTwistingExpert(manifold="computed", gains="paper", dt=dt,
                                         discretisation=disc)  # fmt: skip
            tr = simulate_closed_loop(expert, PAPER_STATE, PAPER_EXO_STATE, 30.0)
            m[disc] = tracking_metrics(tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"])
        lines.append(
            f"| {dt:g} | {m['explicit']['rms_error']:.3e} | {m['implicit']['rms_error']:.3e} | "
            f"{m['explicit']['torque_tv_per_s']:.3f} | {m['implicit']['torque_tv_per_s']:.3f} |"
        )
    return "\n".join(lines)


def expert_random_starts() -> str:
    """``bench_random_starts.py``: the env's default starts (seeds 0-199), dt 0.01, 30 s."""
    import gymnasium as gym
    import numpy as np

    import pendubot_env  # noqa: F401
    from agents.evaluation.paper import simulate_closed_loop
    from agents.policies.classical import make_expert

    env = gym.make("PendubotTrack-v0", dt=0.01)
    xs, ws = [], []
    for s in range(200):
        _, info = env.reset(seed=s)
        xs.append(info["state"])
        ws.append(info["exo_state"])
    lines = ["| scheme | admissible runs (of 200) | failed seeds |", "|---|---|---|"]
    for disc in ("explicit", "implicit"):
        tr = simulate_closed_loop(make_expert(env, discretisation=disc), np.array(xs),
                                  np.array(ws), 30.0)  # fmt: skip
        q1, q2 = tr["x"][:, :, 0], tr["x"][:, :, 1]
        ok = np.all(np.abs(q2) < np.pi / 2, axis=0) & np.all(
            np.abs(q1 - np.pi / 2) < np.pi / 2, axis=0
        )
        failed = ", ".join(str(int(i)) for i in np.flatnonzero(~ok))
        lines.append(f"| {disc} | {int(ok.sum())} | {failed} |")
    env.close()
    return "\n".join(lines)


def _num(v: float, sig: int) -> str:
    """``v`` to ``sig`` significant digits, small numbers as ``-2.5675e-4``, zero as ``0``."""
    if v == 0.0:
        return "0"
    if abs(v) < 1e-2:
        mant, exp = f"{v:.{sig - 1}e}".split("e")
        return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"
    return f"{v:.{sig}g}"


def expert_manifold() -> str:
    """The zero-output manifold's coefficients: the paper's (Sec. V) and the computed ones."""
    import math

    from controllers.manifold import PAPER_COEFFICIENTS, PAPER_MONOMIALS, computed_manifold

    def monomial(i: int, j: int) -> str:
        parts = [f"w{k}" + (f"^{p}" if p > 1 else "") for k, p in ((1, i), (2, j)) if p]
        return " ".join(parts) or "1"

    order3 = computed_manifold(order=3).paper_order_coefficients()
    order5 = computed_manifold(order=5).coefficients()
    lines = [
        "| coefficient | monomial | paper (Sec. V) | computed, order 3 and 5 (alpha 0.3, "
        "paper's params) |",
        "|---|---|---|---|",
    ]
    for n, ((i, j), paper, mine) in enumerate(
        zip(PAPER_MONOMIALS, PAPER_COEFFICIENTS, order3, strict=True)
    ):
        cell = f"{mine:.8g} (pi/2)" if abs(mine - math.pi / 2) < 1e-15 else _num(mine, 6)
        lines.append(f"| a{n} | {monomial(i, j)} | {_num(paper, 5)} | {cell} |")
    extra = [(k, v) for k, v in order5.items() if sum(k) > 3]
    extra.sort(key=lambda kv: (-kv[0][1], kv[0][0]))
    lines.append(
        "| order 5 only | "
        + ", ".join(monomial(*k) for k, _ in extra)
        + " | — | "
        + ", ".join(_num(v, 6) for _, v in extra)
        + " |"
    )
    return "\n".join(lines)


def expert_gains() -> str:
    """The sliding-surface gains: the paper's and those placed at (-5, -5, -5), with the
    eigenvalues of eq. (42) on the printed parameters."""
    import numpy as np

    from controllers.gains import PAPER_GAINS, compute_gains, sliding_closed_loop_matrix

    def eigenvalues(gains: object) -> tuple[str, Any]:
        ev = np.linalg.eigvals(sliding_closed_loop_matrix(gains))  # type: ignore[arg-type]
        ev = ev[np.lexsort((ev.imag, -ev.real))]
        cells = []
        for z in ev:
            if abs(z.imag) < 1e-3:
                cells.append(_num(float(z.real), 4))
            elif z.imag > 0:
                cells.append(f"{_num(float(z.real), 4)} +- {_num(float(z.imag), 4)}j")
        return ", ".join(cells), np.real(np.poly(ev))

    lines = [
        "| | k1 | k2 | k3 | eigenvalues of eq. (42) on the paper's printed parameters |",
        "|---|---|---|---|---|",
    ]
    placed = compute_gains((-5.0, -5.0, -5.0))
    for name, g in (("paper (Sec. V)", PAPER_GAINS), ("computed, poles (-5, -5, -5)", placed)):
        ev, poly = eigenvalues(g)
        if g is placed:
            ev += " (char. poly " + ", ".join(_num(float(c), 4) for c in poly) + ")"
        lines.append(f"| {name} | {_num(g.k1, 5)} | {_num(g.k2, 5)} | {_num(g.k3, 5)} | {ev} |")
    return "\n".join(lines)


def substeps_accuracy() -> str:
    """``benchmarks/bench_substeps.py``: RK4 substeps at dt = 0.001 against 32 (16) substeps."""
    from bench_substeps import comparisons, markdown

    return markdown(comparisons())


_TRAJECTORIES = (
    ("falling", "`q2 = w2` exactly while `q1` falls from pi/2 to 0 in 1.2 s"),
    ("balancing", "arm up, link 2 vertical, `q2 = 0` (no tracking)"),
    ("solved", "the solution: `q2 = w2`, `q1 = pi/2 - w2`"),
)


def _returns(env_kwargs: dict[str, Any], gamma: float) -> dict[str, tuple[float, int]]:
    """The prescribed trajectories' (return, steps) on the task ``env_kwargs`` (amplitude 1)."""
    import numpy as np

    from pendubot_env.env import task_spec
    from pendubot_env.reward_trajectories import prescribed_return, reward_trajectories

    config, _, exo = task_spec(**env_kwargs)
    w0 = np.array([0.0, 1.0])  # the paper's reference: amplitude 1 rad
    traj = reward_trajectories(config, exo, w0)
    return {k: prescribed_return(traj[k], config, exo, w0, gamma) for k, _ in _TRAJECTORIES}


def _episode_return(env_id: str, seed: int, expert: bool) -> tuple[float, int]:
    """Return and length of one episode: the expert (``make_policy("expert")``) or uniform
    random actions (``action_space.sample()`` seeded with ``seed``)."""
    import gymnasium as gym
    import numpy as np

    import pendubot_env  # noqa: F401
    from agents.policies.registry import make_policy

    with warnings.catch_warnings():  # v1 is "out of date" (v2 is the default): intended here
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(env_id)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    policy = make_policy("expert") if expert else None
    state, start, done, total, n = None, True, False, 0.0, 0
    while not done:
        if policy is None:
            a = env.action_space.sample()
        else:
            a, state = policy.predict(obs, state, np.array([start]), deterministic=True)
        start = False
        obs, r, term, trunc, _ = env.step(a)
        total, n, done = total + float(r), n + 1, term or trunc
    env.close()
    return total, n


def rl_returns_v1() -> str:
    """Returns on v1 and v0 of the prescribed trajectories, the expert and random actions."""
    from pendubot_env.config import V1_REWARD

    v1, v0 = _returns(dict(V1_REWARD), 1.0), _returns({}, 1.0)
    lines = ["| trajectory (amplitude 1 rad, 30 s) | return on v1 | on v0 |", "|---|---|---|"]
    for key, label in _TRAJECTORIES:
        (r1, n1), (r0, _) = v1[key], v0[key]
        end = f" (terminates at {n1 * 0.01:.2f} s)" if n1 < 3000 else ""
        lines.append(f"| {label}{end} | {r1:.0f} | {r0:.0f} |")
    expert = [_episode_return("PendubotTrack-v1", s, True)[0] / 3000 for s in range(4)]
    lines.append("| the expert (`make_policy(\"expert\")`, 30-s episodes, seeds 0-3) | "
                 f"{min(expert):.3f}-{max(expert):.3f} x 3000 | |")  # fmt: skip
    rnd = [_episode_return("PendubotTrack-v1", s, False) for s in range(5)]
    steps = [n for _, n in rnd]
    lines.append(f"| uniform random actions (seeds 0-4, falls in {min(steps)}-{max(steps)} steps)"
                 f" | {min(r for r, _ in rnd):.0f}-{max(r for r, _ in rnd):.0f} | |")  # fmt: skip
    return "\n".join(lines)


def rl_returns_v2() -> str:
    """Returns of the prescribed trajectories on v2 (gamma 1, 0.99, 0.995) and v1 (0.99)."""
    from pendubot_env.config import V1_REWARD, V2_REWARD

    cols = [_returns(dict(V2_REWARD), g) for g in (1.0, 0.99, 0.995)]
    cols.append(_returns(dict(V1_REWARD), 0.99))
    lines = [
        "| trajectory (amplitude 1 rad, 30 s) | v2, gamma 1 | v2, gamma 0.99 | v2, gamma 0.995 "
        "| v1, gamma 0.99 |",
        "|---|---|---|---|---|",
    ]
    for key, label in _TRAJECTORIES:
        cells = [f"{r:.0f}" if r >= 100 else f"{r:.3g}" for r in (c[key][0] for c in cols)]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: name -> (file relative to the repository, function returning the table)
TABLES: dict[str, tuple[str, Callable[[], str]]] = {
    "expert-manifold": ("docs/expert.md", expert_manifold),
    "expert-gains": ("docs/expert.md", expert_gains),
    "expert-reproduce": ("docs/expert.md", expert_reproduce),
    "expert-discretisation": ("docs/expert.md", expert_discretisation),
    "expert-discretisation-computed": ("docs/expert.md", expert_discretisation_computed),
    "expert-random-starts": ("docs/expert.md", expert_random_starts),
    "performance-substeps": ("docs/performance.md", substeps_accuracy),
    "rl-returns-v1": ("docs/rl-experiments.md", rl_returns_v1),
    "rl-returns-v2": ("docs/rl.md", rl_returns_v2),
}


# ------------------------------------------------------------------------- slow tables
# A slow table is rendered from a results file committed under benchmarks/results/ that
# holds its data and its provenance (date, commit, command); ``--slow`` re-measures it
# (minutes to an hour, a quiet machine), every other run re-renders it from the file, and
# ``--check`` checks the block's provenance line and that it is the file's rendering.

PROVENANCE = re.compile(
    r"^\*Measured (\d{4}-\d{2}-\d{2}) at commit ([0-9a-f]{7,40}(?:\+dirty)?) by "
    r"`([^`\n]+)`(?:; [^*\n]+)?\.\*$"
)


#: the first line of a slow block whose results were never measured (no numbers follow it)
PENDING = re.compile(r"^\*Not yet regenerated: `python benchmarks/regenerate_docs\.py --slow "
                     r"--only [a-z0-9-]+` measures it \([^*\n]+\)\.\*$")  # fmt: skip


def pending_line(name: str, cost: str) -> str:
    """The whole block of a slow table not yet measured: the command and its cost."""
    return (f"*Not yet regenerated: `python benchmarks/regenerate_docs.py --slow --only {name}` "
            f"measures it ({cost}).*")  # fmt: skip


def provenance_line(prov: dict[str, Any]) -> str:
    """The first line of a slow block: ``*Measured DATE at commit C by `CMD`; NOTE.*``."""
    note = f"; {prov['note']}" if prov.get("note") else ""
    if prov.get("wall_seconds") is not None:
        note += f"; {prov['wall_seconds']:.0f} s wall"
    return f"*Measured {prov['date']} at commit {prov['commit']} by `{prov['command']}`{note}.*"


def provenance(command: str) -> dict[str, Any]:
    """Date, commit (``+dirty`` if tracked files differ from it), ``command``, the CPU
    affinity and the load, taken before a measurement (the code that runs is the code at that
    moment). ``benchmarks/roa_study.py`` stamps its results with it too."""

    def git(*args: str) -> str:
        try:
            out = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
        except OSError:  # no git
            return "unknown"
        return out.stdout.strip() if out.returncode == 0 else "unknown"

    commit = git("rev-parse", "--short", "HEAD")
    if git("status", "--porcelain", "--untracked-files=no"):
        commit += "+dirty"
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
        "commit": commit,
        "command": command,
        "cpu_affinity": sorted(os.sched_getaffinity(0)),
        "load_average": round(os.getloadavg()[0], 2),
        "cpu": cpu_description(),
        "versions": _versions(),
    }


def cpu_description(text: str | None = None) -> str:
    """The CPU's model name and its widest vector extension (``/proc/cpuinfo``), e.g.
    ``"Intel(R) Xeon(R) Processor, AVX-512"``: RL runs and chaotic closed loops round
    differently on AVX2 and AVX-512 machines (numpy, OpenBLAS and torch pick their kernels by
    CPU), so a result is reproduced to the digit only on the same kind. ``text``: the
    contents of ``/proc/cpuinfo`` (default: read it)."""
    if text is None:
        try:
            text = Path("/proc/cpuinfo").read_text()
        except OSError:
            return "unknown"
    model = re.search(r"^model name\s*:\s*(.+)$", text, re.MULTILINE)
    flags = re.search(r"^flags\s*:\s*(.+)$", text, re.MULTILINE)
    have = set(flags.group(1).split()) if flags else set()
    isa = "AVX-512" if "avx512f" in have else "AVX2" if "avx2" in have else "no AVX2"
    return f"{model.group(1).strip() if model else 'unknown'}, {isa}"


def _versions() -> dict[str, str]:
    """The versions of the libraries that decide a measurement's floating point."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("numpy", "numba", "torch", "stable-baselines3"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out


def _cell(v: Any, spec: str = ".3g") -> str:
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    v = float(v)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf"
    if spec.endswith("g"):  # significant digits, small numbers as 1.98e-4
        return _num(v, int(spec[1:-1]))
    return f"{v:{spec}}"


def _write_results(root: Path, rel: str, data: dict[str, Any]) -> None:
    write_results(root / rel, data)


def write_results(path: Path, data: dict[str, Any]) -> None:
    """``data`` as JSON into ``path``, atomically (a temporary file beside it, renamed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
    tmp.replace(path)


# --- the ROA study (benchmarks/roa_study.py, about 15 min on one core)
ROA_RESULTS = "benchmarks/results/roa_study/results.json"


def measure_roa(root: Path) -> None:
    """Run the ROA study; it writes its results and figures into ``root``."""
    out = root / "benchmarks/results/roa_study"
    subprocess.run([sys.executable, str(ROOT / "benchmarks/roa_study.py"), "--out", str(out)],
                   check=True)  # fmt: skip


def _limit(tau: Any) -> str:
    return "no limit" if tau == "inf" else f"{tau:g} N m"


def _ci(r: dict[str, Any]) -> str:
    lo, hi = r["ci"]
    return f"{r['fraction']:.3f} [{lo:.3f}, {hi:.3f}]"


def roa_limits(res: dict[str, Any]) -> str:
    """Converged fractions per torque limit and dt (41 x 41 grid) and the random sample's
    Wilson intervals."""
    lim = {(r["policy"], r["tau_max"], r["dt"]): r for r in res["limits"]}
    rnd = {(r["policy"], r["tau_max"]): r for r in res["random"]}
    labels = list(dict.fromkeys(r["policy"] for r in res["limits"]))
    n = res["config"]["n_random"]
    lines = [
        "| policy | 4 N m, dt 0.01 | 4 N m, dt 0.001 | no limit, dt 0.01 | no limit, dt 0.001 "
        f"| {n} random starts, 4 N m (95 % CI) | {n} random starts, no limit (95 % CI) "
        "| largest torque of a converging start, no limit (N m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in labels:
        cells = [_cell(lim[p, t, d]["fraction"], ".3f") if (p, t, d) in lim else "-"
                 for t in (4.0, "inf") for d in (0.01, 0.001)]  # fmt: skip
        peak = lim.get((p, "inf", 0.01), {}).get("peak_torque_converged")
        cells += [_ci(rnd[p, 4.0]), _ci(rnd[p, "inf"]), _cell(peak, ".3g")]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def roa_grid(res: dict[str, Any]) -> str:
    """The grid fraction against the points per axis."""
    grids = sorted({r["grid"] for r in res["grid"]})
    by = {(r["policy"], r["tau_max"], r["grid"]): r["fraction"] for r in res["grid"]}
    rnd = {(r["policy"], r["tau_max"]): r for r in res["random"]}
    keys = list(dict.fromkeys((r["policy"], r["tau_max"]) for r in res["grid"]))
    lines = [
        "| policy | limit | " + " | ".join(f"{g} x {g}" for g in grids)
        + f" | {res['config']['n_random']} random starts (95 % CI) |",
        "|---|---|" + "---|" * (len(grids) + 1),
    ]  # fmt: skip
    for p, t in keys:
        cells = [_cell(by.get((p, t, g)), ".4f") for g in grids]
        lines.append(f"| {p} | {_limit(t)} | " + " | ".join(cells) + f" | {_ci(rnd[p, t])} |")
    return "\n".join(lines)


def roa_velocities(res: dict[str, Any]) -> str:
    """The (dq1, dq2) plane at the paper's angles."""
    by = {(r["policy"], r["tau_max"]): r for r in res["velocities"]}
    labels = list(dict.fromkeys(r["policy"] for r in res["velocities"]))
    lines = ["| policy | 4 N m | no limit | largest torque of a converging start, no limit "
             "(N m) |", "|---|---|---|---|"]  # fmt: skip
    for p in labels:
        a, b = by[p, 4.0], by[p, "inf"]
        lines.append(f"| {p} | {a['fraction']:.3f} | {b['fraction']:.3f} | "
                     f"{_cell(b['peak_torque_converged'])} |")  # fmt: skip
    return "\n".join(lines)


def roa_phases(res: dict[str, Any]) -> str:
    """The (q1, q2) plane at the four quarter phases of the reference."""
    phases = list(dict.fromkeys(r["phase"] for r in res["phases"]))
    by = {(r["policy"], r["tau_max"], r["phase"]): r["fraction"] for r in res["phases"]}
    labels = list(dict.fromkeys(r["policy"] for r in res["phases"]))
    head = [f"w0 phase {ph}, {_limit(t)}" for t in (4.0, "inf") for ph in phases]
    lines = ["| policy | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
    for p in labels:
        cells = [_cell(by[p, t, ph], ".3f") for t in (4.0, "inf") for ph in phases]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def nlr_oscillation(res: dict[str, Any]) -> str:
    """The nonlinear regulator's error near t = 11 s in the paper's case."""
    osc = res["oscillation"]
    lines = ["| case | max abs e, 8-10 s (rad) | max abs e, 10-13 s (rad) | RMS e, 10-20 s (rad) "
             "| peak frequency of e, 10-13 s (Hz) |", "|---|---|---|---|---|"]  # fmt: skip
    for name, r in osc["runs"].items():
        lines.append(
            f"| {name} | {r['max_error_8_10']:.3g} | {r['max_error_10_13']:.3g} | "
            f"{r['rms_error_10_20']:.3g} | {r['peak_frequency_10_13_hz']:.2f} |"
        )
    mu = osc["most_unstable"]
    amp = ", ".join(f"{v:.3g} at dt {k}" for k, v in osc["amplification_9_13"].items())
    g_lo, g_hi = osc["abs_g4_range"]
    lines += [
        "",
        "| frozen-time linearisation along x_ss(w(t)), fixed LQR gain | value |",
        "|---|---|",
        f"| most unstable eigenvalue of A(w) - B(w) K (at t = {mu['t']:.2f} s) | "
        f"{mu['real']:.3g} +- {mu['imag']:.3g}j 1/s ({mu['hz']:.2f} Hz) |",
        f"| time per 20 s with an unstable frozen loop | {osc['unstable_time']:.1f} s |",
        f"| abs g4 at that time / over the period | {osc['abs_g4_at_most_unstable']:.1f} / "
        f"{g_lo:.1f} to {g_hi:.1f} |",
        f"| largest gain of the linearised sampled loop over [9, 13] s | {amp} |",
    ]
    return "\n".join(lines)


# --- pendubot compare (suite v1, every controller and shipped agent, about 1 min)
COMPARE_RESULTS = "benchmarks/results/compare/summary.json"
COMPARE_COMMAND = "python -m agents.cli compare --out DIR"


def measure_compare(root: Path) -> None:
    """``pendubot compare`` on every policy; keeps its summary rows."""
    from agents.cli import main as pendubot

    prov = provenance(COMPARE_COMMAND)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        if pendubot(["compare", "--out", str(Path(tmp) / "cmp")]) != 0:
            raise RuntimeError("pendubot compare failed")
        with (Path(tmp) / "cmp" / "summary.csv").open() as fh:
            rows = list(csv.DictReader(fh))
    prov["wall_seconds"] = round(time.perf_counter() - t0, 1)
    _write_results(root, COMPARE_RESULTS, {"provenance": prov, "rows": rows})


_COMPARE_COLUMNS = (
    ("success_nominal", "success nominal", ".2f"),
    ("success_reference", "success reference", ".2f"),
    ("success_plant", "success plant", ".3f"), ("rms_error", "RMS error (rad)", ".3g"),
    ("max_error", "max error (rad)", ".3g"), ("convergence_time", "convergence (s)", ".3g"),
    ("control_effort", "effort (N² m² s)", ".3g"), ("peak_torque", "peak torque (N m)", ".3g"),
    ("saturation_fraction", "saturation", ".2g"), ("torque_tv_per_s", "TV/s (N m/s)", ".3g"),
    ("hf_power_share", "HF share", ".2g"), ("roa_fraction", "ROA", ".3f"),
)  # fmt: skip


def _compare_table(rows: list[dict[str, Any]], columns: Any) -> str:
    lines = ["| policy | " + " | ".join(c[1] for c in columns) + " |",
             "|---|" + "---|" * len(columns)]  # fmt: skip
    for r in rows:
        cells = [_cell(float(r[k]) if r[k] not in ("", None) else None, f) for k, _, f in columns]
        lines.append(f"| {r['policy']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def compare_controllers(res: dict[str, Any]) -> str:
    """Every controller on suite v1."""
    from agents.policies.registry import POLICY_NAMES

    rows = [r for r in res["rows"] if r["policy"] in POLICY_NAMES]
    return _compare_table(rows, _COMPARE_COLUMNS)


def compare_agents(res: dict[str, Any]) -> str:
    """The shipped RL agents on suite v1."""
    from agents.policies.registry import POLICY_NAMES

    rows = [r for r in res["rows"] if r["policy"] not in POLICY_NAMES]
    keep = [c for c in _COMPARE_COLUMNS if c[0] in (
        "success_nominal", "success_reference", "success_plant", "rms_error",
        "control_effort", "torque_tv_per_s", "roa_fraction")]  # fmt: skip
    return _compare_table(rows, keep)


def readme_compare(res: dict[str, Any]) -> str:
    """The README's excerpt of the comparison."""
    order = ("expert", "nonlinear-regulator", "block-control", "first-order-smc")
    by = {r["policy"]: r for r in res["rows"]}
    shown = ("success_nominal", "success_plant", "rms_error", "torque_tv_per_s", "roa_fraction")
    keep = [c for c in _COMPARE_COLUMNS if c[0] in shown]
    return _compare_table([by[p] for p in order], keep)


# --- pendubot robustness (sweep v1, the controllers, about 2 min)
ROBUSTNESS_RESULTS = "benchmarks/results/robustness/scores.json"
ROBUSTNESS_COMMAND = "python -m agents.cli robustness --no-progress --policy CONTROLLERS --out DIR"


def measure_robustness(root: Path) -> None:
    """``pendubot robustness`` on the controllers; keeps the score table."""
    from agents.cli import main as pendubot
    from agents.policies.registry import POLICY_NAMES

    prov = provenance(ROBUSTNESS_COMMAND)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rob"
        argv = ["robustness", "--no-progress", "--policy", *POLICY_NAMES, "--out", str(out)]
        if pendubot(argv) != 0:
            raise RuntimeError("pendubot robustness failed")
        text = (out / "robustness.md").read_text()
    prov["wall_seconds"] = round(time.perf_counter() - t0, 1)
    start = text.index("| axis | levels |")
    table = text[start : text.index("\n\n", start)].splitlines()
    worst: dict[str, list[str]] = {}  # axis -> its "worst RMS per level" table
    for m in re.finditer(r"^### (\S+) \(.*?\n\n((?:\|.*\n)+)", text, re.MULTILINE):
        worst[m.group(1)] = m.group(2).splitlines()
    _write_results(root, ROBUSTNESS_RESULTS, {"provenance": prov, "table": table,
                                              "worst_rms": worst})  # fmt: skip


def robustness_scores(res: dict[str, Any]) -> str:
    """Score per axis and policy (the sweep's table)."""
    return "\n".join(res["table"])


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def robustness_worst(res: dict[str, Any]) -> str:
    """The expert's and block control's worst steady-state RMS error per level, every axis
    (``✗``: the level does not track)."""
    lines = ["| axis | policy | worst steady-state RMS error per level (rad) |", "|---|---|---|"]
    for axis, tab in res["worst_rms"].items():
        head = _cells(tab[0])
        for policy in ("expert", "block-control"):
            col = head.index(policy)
            per = [f"{_cells(r)[0]}: {_cells(r)[col]}" for r in tab[2:]]
            lines.append(f"| {axis} | {policy} | " + ", ".join(per) + " |")
    return "\n".join(lines)


def readme_robustness(res: dict[str, Any]) -> str:
    """The mean scores, without the zero-torque floor."""
    head = [c.strip() for c in res["table"][0].strip("|").split("|")][2:]
    mean = [c.strip().strip("*") for c in res["table"][-1].strip("|").split("|")][2:]
    keep = [(h, m) for h, m in zip(head, mean, strict=True) if h != "zero"]
    return "\n".join([
        "| " + " | ".join(h for h, _ in keep) + " |", "|" + "---|" * len(keep),
        "| " + " | ".join(m for _, m in keep) + " |",
    ])  # fmt: skip


# --- benchmarks/rl_comparison.py: v2 (the default, 3 seeds, about an hour) and the v0 record
RL_DIR = "benchmarks/results/rl_comparison_v2"
RL_RESULTS = f"{RL_DIR}/results.json"
RL_PROVENANCE = f"{RL_DIR}/provenance.json"
RL_COMMAND = "python benchmarks/rl_comparison.py"
RL_V0_DIR = "benchmarks/results/rl_comparison"
RL_V0_RESULTS = f"{RL_V0_DIR}/results.json"
RL_V0_PROVENANCE = f"{RL_V0_DIR}/provenance.json"
RL_V0_COMMAND = f"python benchmarks/rl_comparison.py --env PendubotTrack-v0 --out {RL_V0_DIR}"


def _rl_measure(
    command: str, rel_dir: str, env_args: tuple[str, ...] = ()
) -> Callable[[Path], None]:
    """Re-run an RL comparison (about an hour) into ``root / rel_dir`` and its report, and
    record the provenance (``command`` is how the committed provenance names the run)."""

    def measure(root: Path) -> None:
        prov = provenance(command)
        t0 = time.perf_counter()
        script = str(ROOT / "benchmarks/rl_comparison.py")
        run_args = [*env_args, "--out", str(root / rel_dir)]
        subprocess.run([sys.executable, script, *run_args], check=True)
        subprocess.run([sys.executable, script, *run_args, "--report"], check=True)
        prov["wall_seconds"] = round(time.perf_counter() - t0, 1)
        _write_results(root, f"{rel_dir}/provenance.json", prov)

    measure.__name__ = "measure_rl_" + Path(rel_dir).name
    return measure


measure_rl = _rl_measure(RL_COMMAND, RL_DIR)
measure_rl_v0 = _rl_measure(RL_V0_COMMAND, RL_V0_DIR, ("--env", "PendubotTrack-v0"))


def rl_table(res: dict[str, Any]) -> str:
    """The whole comparison table (``benchmarks/rl_comparison.py``'s ``table.md``)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from rl_comparison import comparison_table
    finally:
        sys.path.pop(0)
    return str(comparison_table(res))


def rl_seeds(method: str) -> Callable[[dict[str, Any]], str]:
    """One method of the RL comparison with the package defaults, per seed: its best
    checkpoint and its final model (the same model for BC, which has no RL phase)."""

    def render(res: dict[str, Any]) -> str:
        lines = [
            "| seed | train wall (s) | env-steps | model | nominal success | nominal RMS e (rad) "
            "| reference success | plant success | plant RMS e (rad) |",
            "|---|---|---|---|---|---|---|---|---|",
        ]

        def cells(suite: dict[str, Any]) -> str:
            nom = suite["nominal"]
            n = round(nom["success_rate"] * nom["episodes"])
            return (
                f"{nom['success_rate']:.2f} ({n}/{nom['episodes']}) | "
                f"{_cell(nom['rms_error_median'], '.3g')}"
                f" | {suite['reference']['success_rate']:.2f} | "
                f"{suite['plant']['success_rate']:.2f} | "
                f"{_cell(suite['plant']['rms_error_median'], '.3g')}"
            )

        for job in res["methods"][method]["jobs"]:
            lines.append(
                f"| {job['seed']} | {job['train_wall_time']:.0f} | {job['env_steps']} | best "
                f"| {cells(job['suite'])} |"
            )
            if job.get("suite_final") is not None:
                lines.append(f"| {job['seed']} | | | final | {cells(job['suite_final'])} |")
        lines.append(f"| expert | | | | {cells(res['expert']['suite'])} |")
        return "\n".join(lines)

    render.__name__ = f"rl_seeds_{method}"
    return render


rl_ppo_seeds = rl_seeds("ppo")


def readme_rl(res: dict[str, Any]) -> str:
    """The README's RL table: mean over the seeds of each method."""

    def mean(jobs: list[dict[str, Any]], cat: str, key: str, spec: str) -> str:
        v = [j["suite"][cat][key] for j in jobs]
        fin = [float(x) for x in v if x is not None and math.isfinite(float(x))]
        if spec == "rms" and not fin:
            return "all episodes fall"
        if spec == "rms":
            return _cell(sum(fin) / len(fin), ".2g")  # 9.6e-3, 0.035
        return f"{sum(fin) / len(fin):.2f}"  # a rate: 0.90 is not 0.9019 rounded to 0.9

    def row(label: str, seeds: str, steps: str, jobs: list[dict[str, Any]]) -> str:
        cells = [
            label, seeds, steps, mean(jobs, "nominal", "success_rate", "rate"),
            mean(jobs, "nominal", "rms_error_median", "rms"),
            mean(jobs, "reference", "success_rate", "rate"),
            mean(jobs, "plant", "success_rate", "rate"),
        ]  # fmt: skip
        return "| " + " | ".join(cells) + " |"

    names = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "bc": "BC",
             "bc+ppo": "BC + PPO fine-tuning", "bc+dagger": "BC + DAgger",
             "residual": "residual PPO over the expert", "tqc": "TQC", "crossq": "CrossQ",
             "ppo_lstm": "RecurrentPPO", "sac-64envs": "SAC, 64 envs",
             "ppo-1M": "PPO, 1M env-steps"}  # fmt: skip
    lines = [
        "| method | seeds | env-steps | nominal success | nominal RMS (rad) | reference success "
        "| perturbed-plant success |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, m in res["methods"].items():
        jobs = m["jobs"]
        steps = f"{jobs[0]['env_steps'] / 1000:.0f}k"
        lines.append(row(names.get(k, k), str(len(jobs)), steps, jobs))
    lines.append(row("expert", "–", "–", [res["expert"]]))
    return "\n".join(lines)


# --- benchmark scripts that print a Markdown table (speed: a quiet machine)
def script_measure(script: str, args: tuple[str, ...], rel: str) -> Callable[[Path], None]:
    """Run ``benchmarks/SCRIPT ARGS`` and keep the first Markdown table it prints (and the
    lines before it, which state the machine) in ``rel`` with the provenance."""

    def measure(root: Path) -> None:
        command = " ".join(["python", f"benchmarks/{script}", *args])
        prov = provenance(command)
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *args],
                             check=True, capture_output=True, text=True).stdout  # fmt: skip
        prov["wall_seconds"] = round(time.perf_counter() - t0, 1)
        lines = out.splitlines()
        start = next(i for i, ln in enumerate(lines) if ln.startswith("|"))
        end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")),
                   len(lines))  # fmt: skip
        prov["note"] = "; ".join(ln.strip() for ln in lines[:start] if ln.strip())
        _write_results(root, rel, {"provenance": prov, "table": lines[start:end]})

    measure.__name__ = f"measure_{Path(script).stem}"
    return measure


def script_table(res: dict[str, Any]) -> str:
    """The table a benchmark script printed."""
    return "\n".join(res["table"])


COLD_START_RESULTS = "benchmarks/results/bench_cold_start/table.json"
ROA_TIMING_RESULTS = "benchmarks/results/bench_roa/table.json"
measure_cold_start = script_measure("bench_cold_start.py", (), COLD_START_RESULTS)
measure_roa_timing = script_measure("bench_roa.py", (), ROA_TIMING_RESULTS)
RESIDUAL_SPEED_RESULTS = "benchmarks/results/bench_residual/speed.json"
measure_residual_speed = script_measure("bench_residual.py", ("--speed",), RESIDUAL_SPEED_RESULTS)
MEMORY_BARE_RESULTS = "benchmarks/results/bench_memory/bare.json"
MEMORY_WRAPPED_RESULTS = "benchmarks/results/bench_memory/wrapped.json"
measure_memory_bare = script_measure("bench_memory.py", (), MEMORY_BARE_RESULTS)
measure_memory_wrapped = script_measure(
    "bench_memory.py",
    ("--wrapped", "--steps", "200000", "--every", "20000"),
    MEMORY_WRAPPED_RESULTS,
)


def json_script_measure(script: str, args: tuple[str, ...], rel: str) -> Callable[[Path], None]:
    """Run ``benchmarks/SCRIPT ARGS --json REL`` in ``root``: the script writes its results
    with their provenance (:func:`provenance`) into ``REL``."""

    def measure(root: Path) -> None:
        subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *args, "--json", rel],
                       check=True, cwd=root)  # fmt: skip

    measure.__name__ = f"measure_{Path(script).stem}"
    return measure


# --- benchmarks/bench_vector.py and bench_step_profile.py (speed, about 1 min each)
VECTOR_RESULTS = "benchmarks/results/bench_vector/results.json"
STEP_PROFILE_RESULTS = "benchmarks/results/bench_step_profile/results.json"
measure_vector = json_script_measure("bench_vector.py", (), VECTOR_RESULTS)
measure_step_profile = json_script_measure("bench_step_profile.py", (), STEP_PROFILE_RESULTS)


def performance_vector(res: dict[str, Any]) -> str:
    """``bench_vector.py``'s measurements and the floors of issue #14."""
    lines = ["| measurement | wall clock (median of 5) | CPU time (median) | CPU time (best) |",
             "|---|---|---|---|"]  # fmt: skip
    for name, wall, cpu, best in res["rows"]:
        lines.append(f"| {name} | {wall} | {cpu or '-'} | {best or '-'} |")
    f = res["floors"]
    p = res["provenance"]
    steal = p.get("steal_since_boot")
    lines += [
        "",
        f"CPU affinity {p['cpu_affinity']}, load average {p['load_average']} at the start"
        + (f", hypervisor steal since boot {100 * steal:.1f} %" if steal is not None else "")
        + (
            " (the wall clock well below the CPU time: other processes shared the core)."
            if f["rate_4096_wall"] < 0.8 * f["rate_4096_cpu"]
            else "."
        ),
        "",
        "| floor of issue #14 (N = 4096, one core) | measured | met |",
        "|---|---|---|",
        f"| >= 8M env-steps/s, wall clock | {f['rate_4096_wall'] / 1e6:.2f}M | "
        f"{'yes' if f['rate_4096_wall'] >= 8e6 else '**no**'} |",
        f"| >= 8M env-steps/s, CPU time | {f['rate_4096_cpu'] / 1e6:.2f}M | "
        f"{'yes' if f['rate_4096_cpu'] >= 8e6 else '**no**'} |",
        f"| >= 200x `SyncVectorEnv` | {f['ratio']:.1f}x | "
        f"{'yes' if f['ratio'] >= 200 else '**no**'} |",
    ]
    return "\n".join(lines)


def performance_step_profile(res: dict[str, Any]) -> str:
    """``bench_step_profile.py``: where a batched step's time goes."""
    from bench_step_profile import table

    p = res["provenance"]
    return (f"N = {res['num_envs']}, best of 5 x {res['reps']} calls, process CPU time; CPU "
            f"affinity {p['cpu_affinity']}, load average {p['load_average']} at the start:\n\n"
            + table(res))  # fmt: skip


# --- benchmarks/bench_notebooks.py (quick ~1 min, the whole suite ~6 min, full ~15 min)
NOTEBOOKS_RESULTS = "benchmarks/results/bench_notebooks/results.json"


def measure_notebooks(root: Path) -> None:
    """Every column of ``bench_notebooks.py`` (about 25 min on one core)."""
    subprocess.run([sys.executable, str(ROOT / "benchmarks/bench_notebooks.py"), "--out",
                    str(root / NOTEBOOKS_RESULTS)], check=True)  # fmt: skip


def notebooks_runtime(res: dict[str, Any]) -> str:
    """The notebooks' run times; each column's own provenance below the table."""
    from bench_notebooks import COLUMNS, table

    lines = [table(res), ""]
    titles = {"quick": "quick, alone", "suite": "quick, in the whole suite", "full": "full mode"}
    for col in COLUMNS:
        if col in res["columns"]:
            p = res["columns"][col]["provenance"]
            lines.append(f"* {titles[col]}: {p['date']}, commit {p['commit']}, `{p['command']}`, "
                         f"load average {p['load_average']}, "
                         f"{p['wall_seconds']:.0f} s wall.")  # fmt: skip
        else:
            lines.append(f"* {titles[col]}: not measured (`python benchmarks/bench_notebooks.py "
                         f"--columns {col}`).")  # fmt: skip
    return "\n".join(lines)


# --- benchmarks/ppo_variants.py (the RL runs of docs/rl.md, minutes to an hour per table)
def _variants_measure(table: str) -> Callable[[Path], None]:
    def measure(root: Path) -> None:
        subprocess.run([sys.executable, str(ROOT / "benchmarks/ppo_variants.py"), "--table",
                        table, "--root", str(root)], check=True)  # fmt: skip

    measure.__name__ = f"measure_ppo_variants_{table}"
    return measure


def _span_note(what: str, stages: list[dict[str, Any]]) -> str:
    """``WHAT measured DATES at commit(s) C, load average L at the start of each, ...``: the
    span of several measurements' provenances."""
    dates = sorted(p["date"] for p in stages)
    commits = list(dict.fromkeys(p["commit"] for p in stages))
    loads = [p["load_average"] for p in stages]
    span = dates[0] if dates[0] == dates[-1] else f"{dates[0]} to {dates[-1]}"
    lo, hi = f"{min(loads):.1f}", f"{max(loads):.1f}"
    return (f"{what} measured {span} at commit{'s' if len(commits) > 1 else ''} "
            f"{', '.join(commits)}, load average {lo if lo == hi else f'{lo}-{hi}'} at the start "
            "of each, on a shared, noisy machine")  # fmt: skip


def _variants_provenance(res: dict[str, Any], table: str) -> dict[str, Any]:
    """The block's provenance: the latest job's, with the span of the jobs in the note."""
    jobs = list(res["jobs"].values())
    prov = dict(res["provenance"])
    prov["command"] = f"python benchmarks/ppo_variants.py --table {table}"
    what = f"{len(jobs)} run{'s' if len(jobs) > 1 else ''}"
    prov["note"] = _span_note(what, [j["provenance"] for j in jobs])
    return prov


def _sr(cat: dict[str, Any]) -> str:
    return f"{cat['success_rate']:.2f}"


def _rms(cat: dict[str, Any]) -> str:
    v = cat["rms_error_median"]
    return "inf" if v == "inf" else _num(float(v), 3)


def _missing_row(table: str, name: str, seed: int, ncols: int) -> str:
    cmd = f"python benchmarks/ppo_variants.py --table {table} --variants {name} --seeds {seed}"
    return f"| {seed} | not measured yet: `{cmd}` |" + " |" * (ncols - 2)


def _default_runs(table: str) -> Callable[[dict[str, Any]], str]:
    """Per seed: wall, env-steps/s, the best and the final checkpoint on suite v1 (under a
    row naming each variant if the table has several)."""
    from ppo_variants import TABLES, VARIANTS

    def render(res: dict[str, Any]) -> str:
        lines = [
            "| seed | wall (s) | env-steps/s | model | nominal success | nominal RMS e (rad) "
            "| reference success | plant success |",
            "|---|---|---|---|---|---|---|---|",
        ]
        names = TABLES[table][0]
        for name in names:
            if len(names) > 1:  # a row naming the variant above its seeds
                lines.append(f"| **{VARIANTS[name].label}** |" + " |" * 7)
            for seed in VARIANTS[name].seeds:
                j = res["jobs"].get(f"{name}:{seed}")
                if j is None:
                    lines.append(_missing_row(table, name, seed, 8))
                    continue
                for model in ("best", "final"):
                    m = j[model]
                    if m is None:
                        continue
                    head = (f"| {seed} | {j['wall_s']:.0f} | {j['env_steps_per_s']:,.0f} "
                            if model == "best" else "| | | ")  # fmt: skip
                    at = j.get("best_env_steps")
                    label = f"best ({at / 1e6:.2f}M)" if model == "best" and at else model
                    lines.append(head + f"| {label} | {_sr(m['nominal'])} | {_rms(m['nominal'])} "
                                 f"| {_sr(m['reference'])} | {_sr(m['plant'])} |")  # fmt: skip
        if "expert" in res:
            e = res["expert"]["suite"]
            lines.append(f"| expert | | | | {_sr(e['nominal'])} | {_rms(e['nominal'])} | "
                         f"{_sr(e['reference'])} | {_sr(e['plant'])} |")  # fmt: skip
        return "\n".join(lines)

    return render


def _variants_table(table: str, title: str) -> Callable[[dict[str, Any]], str]:
    """One row per variant of ``table``: its seeds' best and final checkpoints (nominal
    success, RMS); ``title`` heads the first column."""
    return lambda res: _variants_rows(res, table, title)


def _variants_rows(res: dict[str, Any], table: str, title: str) -> str:
    from ppo_variants import TABLES, VARIANTS

    lines = [
        f"| {title} | seeds | best: nominal success | best: nominal RMS (rad) | final: nominal "
        "success | final: nominal RMS (rad) |",
        "|---|---|---|---|---|---|",
    ]
    for name in TABLES[table][0]:
        v = VARIANTS[name]
        jobs = [res["jobs"].get(f"{name}:{s}") for s in v.seeds]
        seeds = " / ".join(str(s) for s in v.seeds)
        if any(j is None for j in jobs):
            cmd = f"python benchmarks/ppo_variants.py --table {table} --variants {name}"
            lines.append(f"| {v.label} | {seeds} | not measured yet: `{cmd}` | | | |")
            continue

        def cells(model: str, fn: Callable[[dict[str, Any]], str], jobs: Any = jobs) -> str:
            return " / ".join("-" if j[model] is None else fn(j[model]["nominal"]) for j in jobs)

        lines.append(f"| {v.label} | {seeds} | {cells('best', _sr)} | {cells('best', _rms)} | "
                     f"{cells('final', _sr)} | {cells('final', _rms)} |")  # fmt: skip
    return "\n".join(lines)


variants_table = _variants_table(
    "v2-prototypes", "variant (PendubotTrack-v2, one change to the entry of 2026-12-18)"
)


def bc_finetune_table(res: dict[str, Any]) -> str:
    """PPO fine-tuning of the seed-0 clone, one row per variant: the held-out RMS at the
    clone, half-way and at the end, and the best and final checkpoints on suite v1."""
    from ppo_variants import TABLES, VARIANTS

    lines = [
        "| variant | held-out RMS (rad): clone / half-way / end | best: nominal success / RMS, "
        "reference, plant | final: nominal success / RMS, reference, plant |",
        "|---|---|---|---|",
    ]

    def score(m: dict[str, Any] | None) -> str:
        if m is None:
            return "-"
        return (f"{_sr(m['nominal'])} / {_rms(m['nominal'])}, {_sr(m['reference'])}, "
                f"{_sr(m['plant'])}")  # fmt: skip

    def held(v: Any) -> str:
        return "falls" if v == "inf" or not math.isfinite(float(v)) else _num(float(v), 2)

    for name in TABLES["bc-finetune"][0]:
        v = VARIANTS[name]
        j = res["jobs"].get(f"{name}:{v.seeds[0]}")
        if j is None:
            cmd = f"python benchmarks/ppo_variants.py --table bc-finetune --variants {name}"
            lines.append(f"| {v.label} | not measured yet: `{cmd}` | | |")
            continue
        curve = j.get("heldout_rms") or []
        pts = [curve[0], curve[len(curve) // 2], curve[-1]] if curve else []
        lines.append(f"| {v.label} | {' / '.join(held(r) for _, r in pts)} | {score(j['best'])} "
                     f"| {score(j['final'])} |")  # fmt: skip
    return "\n".join(lines)


def algo_speed(res: dict[str, Any]) -> str:
    """Env-steps/s of each algorithm on v1 (short runs; between the first and last
    evaluation, the last one included)."""
    from ppo_variants import TABLES, VARIANTS

    lines = ["| algorithm | envs | env-steps | env-steps/s (between the first and the last "
             "evaluation) | env-steps/s (whole training) |", "|---|---|---|---|---|"]  # fmt: skip
    for name in TABLES["algo-speed"][0]:
        v = VARIANTS[name]
        j = res["jobs"].get(f"{name}:{v.seeds[0]}")
        if j is None:
            lines.append(f"| {v.label} | {v.n_envs} | not measured yet | | |")
            continue
        span = j.get("eval_span_env_steps_per_s")
        lines.append(f"| {v.label} | {v.n_envs} | {j['env_steps']} | "
                     f"{'-' if span is None else f'{span:,.0f}'} | "
                     f"{j['env_steps_per_s']:,.0f} |")  # fmt: skip
    return "\n".join(lines)


def _variants_slow(
    table: str, render: Callable[[dict[str, Any]], str], file: str = "docs/rl-experiments.md"
) -> SlowTable:
    from ppo_variants import TABLES, results_file

    return SlowTable(file, results_file(table), render, _variants_measure(table),
                     pending=TABLES[table][1],
                     provenance_of=lambda res: _variants_provenance(res, table),
                     is_measured=lambda res: bool(res.get("jobs")))  # fmt: skip


# --- benchmarks/tune_study.py (pendubot tune's run of docs/rl.md, 8 min on 2026-12-21)
TUNE_RESULTS = "benchmarks/results/tune/ppo.json"
TUNE_COST = "about 10 min: 8 trials of up to 1M env-steps, then two runs of 3M"


def measure_tune(root: Path) -> None:
    subprocess.run([sys.executable, str(ROOT / "benchmarks/tune_study.py"), "--root",
                    str(root)], check=True)  # fmt: skip


def _g(v: Any, sig: int = 2) -> str:
    return _num(float(v), sig) if isinstance(v, int | float) else str(v)


def tune_trials(res: dict[str, Any]) -> str:
    """One row per trial of the study: its state, its best held-out evaluation, its
    sampled hyperparameters and its wall time."""
    study = res["study"]
    lines = [
        "| trial | state | evaluations | best held-out eval: success, RMS (rad), return, at "
        "env-steps | lr | n_steps | minibatches | epochs | GAE | clip | ent_coef | log_std_init "
        "| width | gamma | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in study["trials"]:
        ev, p = t["best_eval"] or {}, t["params"]
        rms = ev.get("rms_error_median")
        at = ev.get("env_steps")
        best = ("-" if not ev else f"{ev['success_rate']:.2f}, {_rms({'rms_error_median': rms})}"
                f", {float(ev['mean_return']):.0f}, {at / 1e6:.2f}M")  # fmt: skip
        num = f"**{t['number']}**" if t["number"] == study["best_trial"] else str(t["number"])
        lines.append(
            f"| {num} | {t['state']} | {t['evals']} | {best} | {_g(p['learning_rate'])} | "
            f"{p['n_steps']} | {p['minibatches']} | {p['n_epochs']} | {p['gae_lambda']} | "
            f"{p['clip_range']} | {_g(p['ent_coef'])} | {float(p['log_std_init']):.2f} | "
            f"{p['width']} | {p['gamma']} | {float(t['wall_time'] or 0):.0f} |"
        )
    return "\n".join(lines)


def tuned_vs_default(res: dict[str, Any]) -> str:
    """The default entry and the study's best trial, each trained at the entry's budget:
    the best and the final checkpoint on suite v1."""
    lines = [
        "| hyperparameters | env-steps | train wall (s) | env-steps/s | model | nominal success "
        "| nominal RMS (rad) | reference success | reference RMS | plant success | plant RMS |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    labels = {"default": "default (`ppo.yml` at the study's commit)",
              "tuned": f"the study's best (trial {res['study']['best_trial']})"}  # fmt: skip
    for name in ("default", "tuned"):
        j = res["jobs"].get(name)
        if j is None:
            lines.append(f"| {labels[name]} | not measured yet: `python benchmarks/"
                         "tune_study.py` |" + " |" * 9)  # fmt: skip
            continue
        for model in ("best", "final"):
            m = j[model]
            if m is None:
                continue
            at = j.get("best_env_steps")
            head = "| | | | "
            if model == "best":
                head = (f"| {labels[name]} | {j['env_steps'] / 1e6:.2f}M | "
                        f"{j['train_wall_s']:.0f} | {j['env_steps_per_s']:,.0f} ")  # fmt: skip
            label = f"best ({at / 1e6:.2f}M)" if model == "best" and at else model
            lines.append(head + f"| {label} | {_sr(m['nominal'])} | {_rms(m['nominal'])} | "
                         f"{_sr(m['reference'])} | {_rms(m['reference'])} | {_sr(m['plant'])} "
                         f"| {_rms(m['plant'])} |")  # fmt: skip
    return "\n".join(lines)


def _tune_provenance(res: dict[str, Any]) -> dict[str, Any]:
    """The study's provenance, with the stages' dates and commits in the note."""
    stages = [res["study"]["provenance"]] + [j["provenance"] for j in res["jobs"].values()]
    prov = dict(res["study"]["provenance"])
    prov["command"] = "python benchmarks/tune_study.py"
    prov["note"] = _span_note(f"the study and {len(res['jobs'])} training run(s)", stages)
    return prov


def _tune_slow(render: Callable[[dict[str, Any]], str]) -> SlowTable:
    return SlowTable("docs/rl.md", TUNE_RESULTS, render, measure_tune, pending=TUNE_COST,
                     provenance_of=_tune_provenance,
                     is_measured=lambda res: "study" in res)  # fmt: skip


@dataclass(frozen=True)
class SlowTable:
    """A table rendered from a committed results file (``results``, with its provenance in
    ``provenance`` or under the key ``"provenance"``), re-measured by ``measure``."""

    file: str
    results: str
    render: Callable[[dict[str, Any]], str]
    measure: Callable[[Path], None]
    provenance: str | None = None
    #: if set, a missing results file is not an error: the block then says that the table is
    #: not yet regenerated and what measuring it costs (this text)
    pending: str | None = None
    #: the provenance from the data, if not ``data["provenance"]``
    provenance_of: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    #: with ``pending``: whether a results file holds any measurement yet
    is_measured: Callable[[dict[str, Any]], bool] | None = None

    def load(self, root: Path) -> tuple[dict[str, Any], dict[str, Any]]:
        path = root / self.results
        if not path.is_file():
            raise ValueError(f"{self.results} does not exist (measure it with --slow)")
        data: dict[str, Any] = json.loads(path.read_text())
        if self.provenance is not None:
            prov = json.loads((root / self.provenance).read_text())
        elif self.provenance_of is not None:
            prov = self.provenance_of(data)
        else:
            prov = data["provenance"]
        return data, prov

    def block(self, root: Path, name: str) -> str:
        if self.pending is not None and not (root / self.results).is_file():
            return pending_line(name, self.pending)
        if self.pending is not None and self.is_measured is not None:
            data = json.loads((root / self.results).read_text())
            if not self.is_measured(data):
                return pending_line(name, self.pending)
        data, prov = self.load(root)
        return provenance_line(prov) + "\n\n" + self.render(data)


#: name -> the slow tables (``--slow`` re-measures each ``measure`` once)
SLOW_TABLES: dict[str, SlowTable] = {
    "roa-limits": SlowTable("docs/comparison.md", ROA_RESULTS, roa_limits, measure_roa),
    "roa-grid": SlowTable("docs/comparison.md", ROA_RESULTS, roa_grid, measure_roa),
    "roa-velocities": SlowTable("docs/comparison.md", ROA_RESULTS, roa_velocities, measure_roa),
    "roa-phases": SlowTable("docs/comparison.md", ROA_RESULTS, roa_phases, measure_roa),
    "nlr-oscillation": SlowTable("docs/comparison.md", ROA_RESULTS, nlr_oscillation, measure_roa),
    "compare-controllers": SlowTable(
        "docs/comparison.md", COMPARE_RESULTS, compare_controllers, measure_compare
    ),
    "compare-agents": SlowTable(
        "docs/comparison.md", COMPARE_RESULTS, compare_agents, measure_compare
    ),
    "readme-compare": SlowTable("README.md", COMPARE_RESULTS, readme_compare, measure_compare),
    "robustness-scores": SlowTable(
        "docs/robustness.md", ROBUSTNESS_RESULTS, robustness_scores, measure_robustness
    ),
    "robustness-worst": SlowTable(
        "docs/robustness.md", ROBUSTNESS_RESULTS, robustness_worst, measure_robustness
    ),
    "readme-robustness": SlowTable(
        "README.md", ROBUSTNESS_RESULTS, readme_robustness, measure_robustness
    ),
    "readme-rl": SlowTable("README.md", RL_RESULTS, readme_rl, measure_rl, RL_PROVENANCE),
    "rl-comparison": SlowTable("docs/rl.md", RL_RESULTS, rl_table, measure_rl, RL_PROVENANCE),
    "rl-ppo-seeds": SlowTable("docs/rl.md", RL_RESULTS, rl_ppo_seeds, measure_rl, RL_PROVENANCE),
    "rl-bcppo-seeds": SlowTable(
        "docs/rl-experiments.md", RL_RESULTS, rl_seeds("bc+ppo"), measure_rl, RL_PROVENANCE
    ),
    "rl-residual-seeds": SlowTable(
        "docs/rl-experiments.md", RL_RESULTS, rl_seeds("residual"), measure_rl, RL_PROVENANCE
    ),
    "rl-comparison-v0": SlowTable(
        "docs/rl-experiments.md", RL_V0_RESULTS, rl_table, measure_rl_v0, RL_V0_PROVENANCE
    ),
    "roa-timing": SlowTable(
        "docs/comparison.md", ROA_TIMING_RESULTS, script_table, measure_roa_timing
    ),
    "performance-cold-start": SlowTable(
        "docs/performance.md", COLD_START_RESULTS, script_table, measure_cold_start
    ),
    "performance-vector": SlowTable(
        "docs/performance.md", VECTOR_RESULTS, performance_vector, measure_vector
    ),
    "performance-step-profile": SlowTable(
        "docs/performance.md", STEP_PROFILE_RESULTS, performance_step_profile, measure_step_profile
    ),
    "notebooks-runtime": SlowTable(
        "docs/notebooks.md", NOTEBOOKS_RESULTS, notebooks_runtime, measure_notebooks
    ),
    "rl-v1-default": _variants_slow("v1-default", _default_runs("v1-default")),
    "rl-v1-lin6": _variants_slow("v1-lin6", _default_runs("v1-lin6")),
    "rl-v2-prototypes": _variants_slow("v2-prototypes", variants_table),
    "rl-v2-lin6": _variants_slow("v2-lin6", _default_runs("v2-lin6"), "docs/rl.md"),
    "rl-v2-tuned": _variants_slow("v2-tuned", _default_runs("v2-tuned")),
    "rl-v2-history": _variants_slow(
        "v2-history", _variants_table("v2-history", "observation history (PendubotTrack-v2)")
    ),
    "rl-algo-speed": _variants_slow("algo-speed", algo_speed),
    "rl-bc-finetune": _variants_slow("bc-finetune", bc_finetune_table),
    "rl-residual-speed": SlowTable(
        "docs/rl-experiments.md",
        RESIDUAL_SPEED_RESULTS,
        script_table,
        measure_residual_speed,
        pending="about 1 min",
    ),
    "robustness-memory-bare": SlowTable(
        "docs/robustness.md",
        MEMORY_BARE_RESULTS,
        script_table,
        measure_memory_bare,
        pending="about 1 min: 1e6 random-action steps",
    ),
    "robustness-memory-wrapped": SlowTable(
        "docs/robustness.md",
        MEMORY_WRAPPED_RESULTS,
        script_table,
        measure_memory_wrapped,
        pending="about 1 min: 200 000 steps through the wrapper stack",
    ),
    "rl-tune-trials": _tune_slow(tune_trials),
    "rl-tuned-vs-default": _tune_slow(tuned_vs_default),
}


def _block(name: str) -> re.Pattern[str]:
    return re.compile(
        rf"(<!-- BEGIN GENERATED {re.escape(name)}:[^\n]*-->\n)(.*?)(<!-- END GENERATED "
        rf"{re.escape(name)} -->)",
        re.DOTALL,
    )


def replace_block(text: str, name: str, table: str) -> str:
    """``text`` with the block ``name`` holding ``table``; ``ValueError`` if the markers are
    missing or appear more than once."""
    pattern = _block(name)
    found = pattern.findall(text)
    if len(found) != 1:
        raise ValueError(f"table {name!r}: expected one pair of markers, found {len(found)}")
    return pattern.sub(lambda m: m.group(1) + table + "\n" + m.group(3), text)


# ------------------------------------------------------- the cheap tables' floating point
# The cheap tables are checked to the digit (``--check`` in CI), so they must not depend on
# the machine. Two libraries pick their floating-point code by CPU: numpy's ufunc loops
# (``sin``, ``cos``, ``exp``: AVX-512 versions where the CPU has it) and OpenBLAS's kernels
# (the small matrix products). Their AVX-512 versions round differently in the last bit, and
# where the closed loop chatters (the explicit super-twisting at dt 0.02) that bit grows to
# the third digit (3.956e-02 on an AVX2 machine, 3.974e-02 on an AVX-512 one). So the cheap
# tables are computed in a child process held to the AVX2 code on every x86 machine that has
# AVX2: numpy's AVX-512 targets disabled (``NPY_DISABLE_CPU_FEATURES``, only those this numpy
# dispatches and this CPU has, since numpy refuses others) and OpenBLAS's Haswell kernels
# (``OPENBLAS_CORETYPE``). The slow tables (speed, RL) run on the machine as it is.
_FP_PINNED = "PENDUBOT_DOCS_FP_PINNED"


def pinned_fp_env(environ: dict[str, str] | None = None) -> dict[str, str]:
    """``environ`` (default: this process's) with the floating point of the cheap tables
    held to numpy's and OpenBLAS's AVX2 code (only marked as such on a CPU without AVX2)."""
    env = dict(os.environ if environ is None else environ)
    env[_FP_PINNED] = "1"
    baseline, found = numpy_simd()
    if not {"AVX2", "X86_V3"} & set(baseline + found):
        return env
    wider = [f for f in found if f.startswith("AVX512") or f == "X86_V4"]
    if wider:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(wider)
    env["OPENBLAS_CORETYPE"] = "Haswell"
    return env


def numpy_simd() -> tuple[list[str], list[str]]:
    """numpy's SIMD baseline and the dispatched targets this CPU has (``numpy.show_config``'s
    ``"SIMD Extensions"``: names as ``NPY_DISABLE_CPU_FEATURES`` takes them)."""
    import numpy as np

    simd = (np.show_config(mode="dicts") or {}).get("SIMD Extensions", {})
    return list(simd.get("baseline", [])), list(simd.get("found", []))


def compute_cheap(names: list[str]) -> dict[str, str]:
    """The cheap tables ``names``, computed under :func:`pinned_fp_env` (in a child process,
    since numpy and OpenBLAS read their settings when they load)."""
    if not names:
        return {}
    if os.environ.get(_FP_PINNED) == "1":
        return {name: TABLES[name][1]() for name in names}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "tables.json"
        code = (
            "import json, sys; sys.path.insert(0, sys.argv[1]); import regenerate_docs as rd; "
            "open(sys.argv[2], 'w').write(json.dumps(rd.compute_cheap(sys.argv[3:])))"
        )
        subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent), str(out),
                        *names], env=pinned_fp_env(), check=True)  # fmt: skip
        tables: dict[str, str] = json.loads(out.read_text())
    return tables


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a table is stale")
    parser.add_argument(
        "--slow", action="store_true", help="re-measure the slow tables (minutes to an hour)"
    )
    parser.add_argument(
        "--only", action="append", choices=sorted([*TABLES, *SLOW_TABLES]), help="these tables"
    )
    parser.add_argument("--root", type=Path, default=ROOT, help="the repository (default: this)")
    args = parser.parse_args(argv)
    if args.check and args.slow:
        parser.error("--check measures nothing; it cannot be combined with --slow")
    names = args.only or [*TABLES, *SLOW_TABLES]
    where = {n: TABLES[n][0] if n in TABLES else SLOW_TABLES[n].file for n in names}
    files: dict[Path, str] = {}
    for name in names:  # markers first: a missing one is an error before any computing
        path = args.root / where[name]
        if not path.is_file():
            parser.error(f"{path} does not exist")
        text = files.setdefault(path, path.read_text())
        try:
            replace_block(text, name, "")
        except ValueError as exc:
            parser.error(f"{path}: {exc}")
    if args.slow:
        measured: list[Callable[[Path], None]] = []
        for name in names:
            if name in SLOW_TABLES and SLOW_TABLES[name].measure not in measured:
                measured.append(SLOW_TABLES[name].measure)
                print(f"measuring {name} ({SLOW_TABLES[name].measure.__name__}) ...", flush=True)
                measured[-1](args.root)
    if args.slow:  # the files may have been edited while measuring: render into the new text
        files = {path: path.read_text() for path in files}
    cheap = compute_cheap([name for name in names if name in TABLES])
    stale, malformed = [], []
    for name in names:
        path = args.root / where[name]
        if name in TABLES:
            table = cheap[name]
        else:
            current = _block(name).search(files[path])
            assert current is not None
            first = current.group(2).split("\n", 1)[0]
            if args.check and not (PROVENANCE.match(first) or PENDING.match(first)):
                malformed.append(f"{name} ({where[name]}): {first[:80]!r}")
            try:
                table = SLOW_TABLES[name].block(args.root, name)
            except (ValueError, KeyError, OSError) as exc:
                parser.error(f"table {name!r}: {exc}")
        new = replace_block(files[path], name, table)
        if new != files[path]:
            stale.append(f"{name} ({where[name]})")
        files[path] = new
    if args.check:
        if malformed:
            print("malformed provenance lines: " + "; ".join(malformed), file=sys.stderr)
        if stale:
            print("stale tables: " + ", ".join(stale), file=sys.stderr)
            print("regenerate: python benchmarks/regenerate_docs.py", file=sys.stderr)
        if stale or malformed:
            return 1
        print(f"{len(names)} tables up to date")
        return 0
    for path, text in files.items():
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    print(
        f"rewrote {len(stale)} of {len(names)} tables" + (": " + ", ".join(stale) if stale else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
