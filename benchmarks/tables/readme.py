"""The generated tables of ``README.md``: excerpts of the comparison, the RL comparison and
the robustness sweep (slow: rendered from the results files of
:mod:`benchmarks.tables.comparison`, :mod:`~benchmarks.tables.rl` and
:mod:`~benchmarks.tables.robustness`)."""

from __future__ import annotations

import math
from typing import Any

from benchmarks.tables.common import SlowTable, cell
from benchmarks.tables.comparison import (
    COMPARE_COLUMNS,
    COMPARE_RESULTS,
    compare_table,
    measure_compare,
)
from benchmarks.tables.rl import RL_PROVENANCE, RL_RESULTS, measure_rl
from benchmarks.tables.robustness import ROBUSTNESS_RESULTS, measure_robustness


def readme_compare(res: dict[str, Any]) -> str:
    """The README's excerpt of the comparison."""
    order = ("expert", "nonlinear-regulator", "block-control", "first-order-smc")
    by = {r["policy"]: r for r in res["rows"]}
    shown = ("success_nominal", "success_plant", "rms_error", "torque_tv_per_s", "roa_fraction")
    keep = [c for c in COMPARE_COLUMNS if c[0] in shown]
    return compare_table([by[p] for p in order], keep)


def readme_robustness(res: dict[str, Any]) -> str:
    """The mean scores, without the zero-torque floor."""
    head = [c.strip() for c in res["table"][0].strip("|").split("|")][2:]
    mean = [c.strip().strip("*") for c in res["table"][-1].strip("|").split("|")][2:]
    keep = [(h, m) for h, m in zip(head, mean, strict=True) if h != "zero"]
    return "\n".join([
        "| " + " | ".join(h for h, _ in keep) + " |", "|" + "---|" * len(keep),
        "| " + " | ".join(m for _, m in keep) + " |",
    ])  # fmt: skip


def readme_rl(res: dict[str, Any]) -> str:
    """The README's RL table: mean over the seeds of each method."""

    def mean(jobs: list[dict[str, Any]], cat: str, key: str, spec: str) -> str:
        v = [j["suite"][cat][key] for j in jobs]
        fin = [float(x) for x in v if x is not None and math.isfinite(float(x))]
        if spec == "rms" and not fin:
            return "all episodes fall"
        if spec == "rms":
            return cell(sum(fin) / len(fin), ".2g")  # 9.6e-3, 0.035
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


SLOW_TABLES: dict[str, SlowTable] = {
    "readme-compare": SlowTable(COMPARE_RESULTS, readme_compare, measure_compare),
    "readme-rl": SlowTable(RL_RESULTS, readme_rl, measure_rl, RL_PROVENANCE),
    "readme-robustness": SlowTable(ROBUSTNESS_RESULTS, readme_robustness, measure_robustness),
}
