"""The generated tables of ``docs/performance.md``: the RK4 substeps' accuracy (cheap, checked
in CI) and the speed benchmarks (slow: the cold start, the vector env against
``SyncVectorEnv``, where a batched step's time goes; measured on a quiet machine)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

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


SLOW_TABLES: dict[str, SlowTable] = {
    "performance-cold-start": SlowTable(COLD_START_RESULTS, script_table, measure_cold_start),
    "performance-vector": SlowTable(VECTOR_RESULTS, performance_vector, measure_vector),
    "performance-step-profile": SlowTable(
        STEP_PROFILE_RESULTS, performance_step_profile, measure_step_profile
    ),
}
