"""The generated tables of ``docs/performance.md``: the RK4 substeps' accuracy (cheap, checked
in CI) and the speed benchmarks (slow: the cold start, the vector env against
``SyncVectorEnv``, where a batched step's time goes; measured on a quiet machine)."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from benchmarks.provenance import ROOT
from benchmarks.tables.common import SlowTable, json_script_measure, script_measure, script_table


def substeps_accuracy() -> str:
    """``benchmarks/bench_substeps.py``: RK4 substeps at dt = 0.001 against 32 (16) substeps."""
    from benchmarks.bench_substeps import comparisons, markdown

    return markdown(comparisons())


#: name -> the function returning the table
TABLES: dict[str, Callable[[], str]] = {"performance-substeps": substeps_accuracy}

# --- benchmarks/bench_cold_start.py (speed, about 1 min)
COLD_START_RESULTS = "benchmarks/results/bench_cold_start/table.json"
measure_cold_start = script_measure("bench_cold_start", (), COLD_START_RESULTS)

# --- benchmarks/bench_vector.py and bench_step_profile.py (speed, about 1 min each)
VECTOR_RESULTS = "benchmarks/results/bench_vector/results.json"
STEP_PROFILE_RESULTS = "benchmarks/results/bench_step_profile/results.json"
measure_vector = json_script_measure("bench_vector", (), VECTOR_RESULTS)
measure_step_profile = json_script_measure("bench_step_profile", (), STEP_PROFILE_RESULTS)


def performance_vector(res: dict[str, Any]) -> str:
    """``benchmarks.bench_vector``'s measurements and the floors of the vector-env speed
    target (N = 4096 on one core: 8M env-steps/s and 200x ``SyncVectorEnv``)."""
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
        "| floor of the vector-env speed target (N = 4096, one core) | measured | met |",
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
    from benchmarks.bench_step_profile import table

    p = res["provenance"]
    return (f"N = {res['num_envs']}, best of 5 x {res['reps']} calls, process CPU time; CPU "
            f"affinity {p['cpu_affinity']}, load average {p['load_average']} at the start:\n\n"
            + table(res))  # fmt: skip


# --- the waits users see: the single env, the expert, the commands (speed, minutes)
#: the checkout the "before" columns measured: main before the fused single env, the
#: compiled expert and the batched evaluation
BEFORE_COMMIT = "31c9894"
SINGLE_ENV_RESULTS = "benchmarks/results/bench_single_env/results.json"
SINGLE_ENV_BEFORE = "benchmarks/results/bench_single_env/before.json"
EXPERT_RESULTS = "benchmarks/results/bench_expert/results.json"
EXPERT_BEFORE = "benchmarks/results/bench_expert/before.json"
COMMANDS_RESULTS = "benchmarks/results/bench_commands/results.json"
measure_single_env = json_script_measure("bench_single_env", (), SINGLE_ENV_RESULTS)
measure_expert = json_script_measure("bench_expert", (), EXPERT_RESULTS)
COMMANDS_BEFORE = "benchmarks/results/bench_commands/before.json"
measure_commands = json_script_measure("bench_commands", (), COMMANDS_RESULTS)


def _before(rel: str) -> dict[str, Any] | None:
    path = ROOT / rel
    return json.loads(path.read_text()) if path.is_file() else None


def _ratios(res: dict[str, Any], key: str, base: str) -> dict[str, tuple[float, float]]:
    """Each row's (CPU steps/s, CPU ratio to the row named ``base``)."""
    rows = {r[key]: r["cpu"] for r in res["rows"]}
    return {k: (v, v / rows[base]) for k, v in rows.items()}


def _stamp(res: dict[str, Any]) -> str:
    p = res["provenance"]
    return (
        f"{p['date']}, commit {p['commit']}, CPU affinity {p['cpu_affinity']}, "
        f"load {p['load_average']}"
    )


def _rate_rows(what: str, after: dict[str, Any], before: dict[str, Any]) -> list[str]:
    """Steps/s and the ratio to Acrobot-v1 of each row, before and now, as Markdown rows."""
    lines = [
        f"| {what} | steps/s, {BEFORE_COMMIT} | steps/s, now "
        f"| x Acrobot-v1, {BEFORE_COMMIT} | x Acrobot-v1, now |",
        "|---|---|---|---|---|",
    ]
    for name, (rate, ratio) in after.items():
        b_rate, b_ratio = before.get(name, (float("nan"), float("nan")))
        lines.append(f"| {name} | {b_rate:,.0f} | {rate:,.0f} | {b_ratio:.2f} | {ratio:.2f} |")
    return lines


def performance_single_env(res: dict[str, Any]) -> str:
    """``bench_single_env``: the single env's steps/s against Acrobot-v1, before and after."""
    after = _ratios(res, "env", res["baseline"])
    old = _before(SINGLE_ENV_BEFORE)
    before = _ratios(old, "env", old["baseline"]) if old else {}
    lines = _rate_rows("env (unwrapped, random actions)", after, before)
    v2 = after["PendubotTrack-v2"][1]
    lines += ["", f"Process CPU time, median of {res['windows']} windows of {res['steps']} steps, "
              f"both columns in one session ({_stamp(res)}). Target: v2 at 8x Acrobot-v1 or "
              f"more: {'met' if v2 >= 8 else '**not met**'} ({v2:.1f}x)."]  # fmt: skip
    return "\n".join(lines)


def performance_expert(res: dict[str, Any]) -> str:
    """``bench_expert``: the expert's closed loop through ``predict`` and the default suite."""
    base = "Acrobot-v1 (random actions)"
    after = _ratios(res, "loop", base)
    old = _before(EXPERT_BEFORE)
    before = _ratios(old, "loop", base) if old else {}
    lines = _rate_rows("closed loop, one row", after, before)
    s, bs = res["suite"], (old or {}).get("suite", {})
    implicit = after["expert (implicit) + PendubotTrack-v0"][1]
    lines += [
        "",
        "| default suite, expert, batched | wall s | CPU s |",
        "|---|---|---|",
        f"| {BEFORE_COMMIT} | {bs.get('wall_s', float('nan')):.2f} | "
        f"{bs.get('cpu_s', float('nan')):.2f} |",
        f"| now | {s['wall_s']:.2f} | {s['cpu_s']:.2f} |",
        "",
        f"{s['episodes']} episodes of 2000 steps, median of {s['runs']} runs ({_stamp(res)}). "
        f"Targets: the implicit expert through `predict` at 1x Acrobot-v1 or more: "
        f"{'met' if implicit >= 1 else '**not met**'} ({implicit:.2f}x, CPU time); the suite in "
        f"2 s or less: {'met' if s['wall_s'] <= 2 else '**not met**'} by wall clock "
        f"({s['wall_s']:.2f} s), {'met' if s['cpu_s'] <= 2 else '**not met**'} by CPU time.",
    ]
    return "\n".join(lines)


#: the command -> its target, s
COMMAND_TARGETS = {"compare": 30.0, "tests": 150.0}


def _num(row: dict[str, Any], key: str) -> str:
    """``row[key]`` to one decimal, ``-`` where the row or the key is missing."""
    return "-" if key not in row else f"{row[key]:.1f}"


def _command_row(name: str, now: dict[str, Any], old: dict[str, Any]) -> str:
    """One command's line: wall and CPU seconds before and now, the load of each run, and
    the verdict on its target (wall clock)."""
    from benchmarks.bench_commands import COMMANDS

    target = COMMAND_TARGETS.get(name)
    wall = now["median_s"]
    verdict = (
        "" if target is None else f"<= {target:g} s: {'met' if wall <= target else '**not met**'}"
    )
    return (
        f"| `{name}` | {COMMANDS[name][1]} | {_num(old, 'median_s')} | {wall:.1f} | "
        f"{_num(old, 'cpu_s')} | {_num(now, 'cpu_s')} | "
        f"{_num(old, 'load_average')} / {_num(now, 'load_average')} | {verdict} |"
    )


def performance_commands(res: dict[str, Any]) -> str:
    """``bench_commands``: the commands a user waits for, this checkout and the one before
    (``before.json``: an earlier session's rows of the checkout before, for a command whose
    rows hold none)."""
    old_rows = (_before(COMMANDS_BEFORE) or {}).get("rows", [])
    by = {(r["command"], r["tree"]): r for r in [*old_rows, *res["rows"]]}
    lines = [
        f"| command | what | {BEFORE_COMMIT}, wall s | now, wall s | {BEFORE_COMMIT}, CPU s "
        "| now, CPU s | load (before / now) | target |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in dict.fromkeys(r["command"] for r in res["rows"]):
        lines.append(_command_row(name, by[(name, "this")], by.get((name, "other"), {})))
    mine = [r for r in res["rows"] if r["tree"] == "this"]
    stamps = sorted({f"{r.get('date', '?')}, commit {r.get('commit', '?')}" for r in mine})
    cores: dict[str, list[str]] = {}
    for r in mine:
        cores.setdefault(str(r.get("cpu_affinity", "?")), []).append(f"`{r['command']}`")
    affinity = "; ".join(f"{', '.join(c)} on CPUs {a}" for a, c in cores.items())
    runs = sorted({r["runs"] for r in res["rows"]})
    lines += ["", f"Whole processes, median of {'/'.join(map(str, runs))} run(s), alternating "
              f"with the checkout before where both columns come from one session "
              f"({'; '.join(stamps)}; {affinity}). CPU s: the process and its children "
              "(user + system, summed over the cores it used); the load average is the "
              "machine's at the start of each command's runs."]  # fmt: skip
    return "\n".join(lines)


SLOW_TABLES: dict[str, SlowTable] = {
    "performance-cold-start": SlowTable(COLD_START_RESULTS, script_table, measure_cold_start),
    "performance-vector": SlowTable(VECTOR_RESULTS, performance_vector, measure_vector),
    "performance-step-profile": SlowTable(
        STEP_PROFILE_RESULTS, performance_step_profile, measure_step_profile
    ),
    "performance-single-env": SlowTable(
        SINGLE_ENV_RESULTS, performance_single_env, measure_single_env
    ),
    "performance-expert": SlowTable(EXPERT_RESULTS, performance_expert, measure_expert),
    "performance-commands": SlowTable(COMMANDS_RESULTS, performance_commands, measure_commands),
}
