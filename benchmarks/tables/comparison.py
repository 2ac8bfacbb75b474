"""The generated tables of ``docs/comparison.md``: ``pendubot compare`` on every controller and
shipped agent, the region-of-attraction study and the timing of the ROA maps (slow: rendered
from their committed results files)."""

from __future__ import annotations

import csv
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.provenance import provenance, write_results
from benchmarks.tables.common import SlowTable, cell, run_module, script_measure, script_table

# --- the ROA study (python -m benchmarks.roa_study, about 15 min on one core)
ROA_RESULTS = "benchmarks/results/roa_study/results.json"


def measure_roa(root: Path) -> None:
    """Run the ROA study; it writes its results and figures into ``root``."""
    out = root / "benchmarks/results/roa_study"
    run_module("roa_study", "--out", str(out))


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
        cells = [cell(lim[p, t, d]["fraction"], ".3f") if (p, t, d) in lim else "-"
                 for t in (4.0, "inf") for d in (0.01, 0.001)]  # fmt: skip
        peak = lim.get((p, "inf", 0.01), {}).get("peak_torque_converged")
        cells += [_ci(rnd[p, 4.0]), _ci(rnd[p, "inf"]), cell(peak, ".3g")]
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
        cells = [cell(by.get((p, t, g)), ".4f") for g in grids]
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
                     f"{cell(b['peak_torque_converged'])} |")  # fmt: skip
    return "\n".join(lines)


def roa_phases(res: dict[str, Any]) -> str:
    """The (q1, q2) plane at the four quarter phases of the reference."""
    phases = list(dict.fromkeys(r["phase"] for r in res["phases"]))
    by = {(r["policy"], r["tau_max"], r["phase"]): r["fraction"] for r in res["phases"]}
    labels = list(dict.fromkeys(r["policy"] for r in res["phases"]))
    head = [f"w0 phase {ph}, {_limit(t)}" for t in (4.0, "inf") for ph in phases]
    lines = ["| policy | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
    for p in labels:
        cells = [cell(by[p, t, ph], ".3f") for t in (4.0, "inf") for ph in phases]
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
    write_results(root / COMPARE_RESULTS, {"provenance": prov, "rows": rows})


COMPARE_COLUMNS = (
    ("success_nominal", "success nominal", ".2f"),
    ("success_reference", "success reference", ".2f"),
    ("success_plant", "success plant", ".3f"), ("rms_error", "RMS error (rad)", ".3g"),
    ("max_error", "max error (rad)", ".3g"), ("convergence_time", "convergence (s)", ".3g"),
    ("control_effort", "effort (N² m² s)", ".3g"), ("peak_torque", "peak torque (N m)", ".3g"),
    ("saturation_fraction", "saturation", ".2g"), ("torque_tv_per_s", "TV/s (N m/s)", ".3g"),
    ("hf_power_share", "HF share", ".2g"), ("roa_fraction", "ROA", ".3f"),
)  # fmt: skip


def compare_table(rows: list[dict[str, Any]], columns: Any) -> str:
    lines = ["| policy | " + " | ".join(c[1] for c in columns) + " |",
             "|---|" + "---|" * len(columns)]  # fmt: skip
    for r in rows:
        cells = [cell(float(r[k]) if r[k] not in ("", None) else None, f) for k, _, f in columns]
        lines.append(f"| {r['policy']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def compare_controllers(res: dict[str, Any]) -> str:
    """Every controller on suite v1."""
    from agents.policies.registry import POLICY_NAMES

    rows = [r for r in res["rows"] if r["policy"] in POLICY_NAMES]
    return compare_table(rows, COMPARE_COLUMNS)


def compare_agents(res: dict[str, Any]) -> str:
    """The shipped RL agents on suite v1."""
    from agents.policies.registry import POLICY_NAMES

    rows = [r for r in res["rows"] if r["policy"] not in POLICY_NAMES]
    keep = [c for c in COMPARE_COLUMNS if c[0] in (
        "success_nominal", "success_reference", "success_plant", "rms_error",
        "control_effort", "torque_tv_per_s", "roa_fraction")]  # fmt: skip
    return compare_table(rows, keep)


# --- benchmarks/bench_roa.py (the ROA maps' wall time, about 1 min)
ROA_TIMING_RESULTS = "benchmarks/results/bench_roa/table.json"
measure_roa_timing = script_measure("bench_roa", (), ROA_TIMING_RESULTS)


SLOW_TABLES: dict[str, SlowTable] = {
    "compare-controllers": SlowTable(COMPARE_RESULTS, compare_controllers, measure_compare),
    "compare-agents": SlowTable(COMPARE_RESULTS, compare_agents, measure_compare),
    "roa-limits": SlowTable(ROA_RESULTS, roa_limits, measure_roa),
    "roa-grid": SlowTable(ROA_RESULTS, roa_grid, measure_roa),
    "roa-velocities": SlowTable(ROA_RESULTS, roa_velocities, measure_roa),
    "roa-phases": SlowTable(ROA_RESULTS, roa_phases, measure_roa),
    "nlr-oscillation": SlowTable(ROA_RESULTS, nlr_oscillation, measure_roa),
    "roa-timing": SlowTable(ROA_TIMING_RESULTS, script_table, measure_roa_timing),
}
