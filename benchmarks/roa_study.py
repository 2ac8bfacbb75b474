"""The region-of-attraction study: does the super-twisting expert enlarge the region of
attraction with respect to the classical regulators (the paper's claim)?

Every map is :func:`agents.evaluation.roa.region_of_attraction` (one batched closed loop per map,
:func:`agents.evaluation.batch_rollout.run_closed_loop`, the env's kernels, SB3's ``predict``); a
start converges when it does not terminate within 10 s and its RMS error over the last 2 s is below
0.05 rad, as in ``pendubot roa``. Nothing is tuned here: the controllers are the package's,
the expert's super-twisting gains are the paper's ``(M1, M2) = (-1, -1.5)`` scaled by 1, 2,
4 and 8, and the classical regulators keep their designs.

Parts (``results.json`` holds every number, with the date, the commit and the command):

* ``limits``: the (q1, q2) plane at the paper's reference phase, torque limit 4 N m and none,
  dt 0.01 and 0.001, every policy; and, as the fairness check of the gain scaling, block
  control with its rate and the nonlinear regulator with its LQR gain scaled by 2, 4, 8.
* ``random``: a uniform random sample of starts in the same box, dt 0.01: the converged
  fraction with a Wilson 95 % interval (a random sample is what the interval is for).
* ``grid``: the grid fraction against the points per axis (11 ... 161), to show how fine
  the grid must be for the fractions to settle.
* ``velocities``: the (dq1, dq2) plane at the paper's (q1, q2) = (1.3, 0.2), +-4 rad/s.
* ``phases``: the (q1, q2) plane at the three other quarter phases of the reference.
* ``oscillation``: why the nonlinear regulator's error oscillates near t = 11 s in the
  paper's case (the frozen-time linearisation along the steady state, a dt sweep and an
  LQR gain scheduled on the reference phase).

Figures: ``roa_angles.png``, ``roa_velocities.png``, ``roa_grid.png``,
``nlr_oscillation.png`` next to ``results.json``.

    taskset -c 1 python -m benchmarks.roa_study [--out benchmarks/results/roa_study] [--quick]

``--quick`` runs every part on tiny grids and short sweeps (seconds; for the test).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.batch_rollout import batched_closed_loop
from agents.evaluation.roa import (
    DEFAULT_Q1_RANGE,
    DEFAULT_Q2_RANGE,
    UNLIMITED_TORQUE,
    RoaMap,
    plot_maps,
    region_of_attraction,
    simulate_starts,
)
from agents.outputs import atomic_path
from agents.policies.base import Policy
from benchmarks.provenance import ROOT, provenance
from controllers.baselines import BlockControl, NonlinearRegulator
from controllers.policy import SuperTwistingExpert
from controllers.super_twisting import SuperTwistingGains
from pendubot_env.params import ExosystemParams

INF = math.inf
PAPER_W0 = (0.0, 1.0)
#: the reference's four quarter phases: w0 = (sin phi, cos phi)
PHASES = {"0 (paper)": (0.0, 1.0), "pi/2": (1.0, 0.0), "pi": (0.0, -1.0), "3pi/2": (-1.0, 0.0)}
SCALES = (1, 2, 4, 8)
NAMED = ("expert-paper", "block-control", "nonlinear-regulator", "linear-regulator")
#: the policies drawn in the figures
SHOWN = ("expert", "expert M x4", "block-control", "nonlinear-regulator")


def expert_label(scale: int) -> str:
    return "expert" if scale == 1 else f"expert M x{scale}"


def policies() -> list[tuple[str, Callable[[float, float], str | Policy]]]:
    """``(label, build(dt, plant_tau_max))``: the expert with scaled (M1, M2), then the
    named controllers (a name: built by :func:`agents.policies.registry.make_policy`)."""

    def scaled(s: int) -> Callable[[float, float], str | Policy]:
        if s == 1:
            return lambda dt, limit: "expert"
        return lambda dt, limit: SuperTwistingExpert(
            manifold="computed", gains="paper", dt=dt, tau_max=limit,
            discretisation="implicit", st_gains=SuperTwistingGains(-1.0 * s, -1.5 * s),
        )  # fmt: skip

    def named(n: str) -> Callable[[float, float], str | Policy]:
        return lambda dt, limit: n

    out: list[tuple[str, Callable[[float, float], str | Policy]]] = [
        (expert_label(s), scaled(s)) for s in SCALES
    ]
    out += [(n, named(n)) for n in NAMED]
    return out


def scaled_baselines() -> list[tuple[str, Callable[[float, float], str | Policy]]]:
    """The fairness check of the gain scaling: block control with its rate ``lambda`` (5 1/s)
    and the nonlinear regulator with its LQR gain ``K`` scaled by 2, 4, 8 (an LQR gain keeps
    its stability margin when scaled up), for the (q1, q2) maps and the random sample."""

    def block(s: int) -> Callable[[float, float], str | Policy]:
        return lambda dt, limit: BlockControl(rate=5.0 * s, tau_max=limit)

    def regulator(s: int) -> Callable[[float, float], str | Policy]:
        def build(dt: float, limit: float) -> Policy:
            nl = NonlinearRegulator(tau_max=limit)
            nl.K = nl.K * s
            return nl

        return build

    out: list[tuple[str, Callable[[float, float], str | Policy]]] = []
    out += [(f"block-control rate x{s}", block(s)) for s in SCALES[1:]]
    out += [(f"nonlinear-regulator K x{s}", regulator(s)) for s in SCALES[1:]]
    return out


def tau_cell(tau_max: float) -> str | float:
    return "inf" if math.isinf(tau_max) else tau_max


def one_map(label: str, build: Callable[[float, float], str | Policy], *, tau_max: float,
            dt: float, **kw: Any) -> RoaMap:  # fmt: skip
    limit = UNLIMITED_TORQUE if math.isinf(tau_max) else tau_max
    pol = build(dt, limit)
    return region_of_attraction(pol, name=label, dt=dt, tau_max=tau_max, **kw)


def row(label: str, m: RoaMap, **extra: Any) -> dict[str, Any]:
    lo, hi = m.interval()
    pk = m.peak_torque[m.converged] if m.peak_torque is not None else np.zeros(0)
    return {
        "policy": label, "tau_max": tau_cell(m.tau_max), "dt": m.dt, "grid": int(m.q1.size),
        "plane": m.plane, "w0": list(m.w0), "fraction": m.fraction, "grid_ci": [lo, hi],
        "terminated": float(m.terminated.mean()),
        "peak_torque_converged": float(pk.max()) if pk.size else None,
        "seconds": m.seconds, **extra,
    }  # fmt: skip


# --------------------------------------------------------------------------- oscillation
class ScheduledNonlinearRegulator(NonlinearRegulator):
    """The nonlinear regulator with its LQR gain recomputed along the steady state: ``K(w)``
    is the LQR gain (same weights) of the Jacobian linearisation at ``(x_ss(w), c(w))``,
    tabulated over the reference phase and interpolated. An experiment of this study only."""

    def __init__(self, points: int = 721) -> None:
        import control

        from controllers.linear_regulator import DEFAULT_LQR_WEIGHTS
        from pendubot_env.model import jacobian

        super().__init__()
        q, r = DEFAULT_LQR_WEIGHTS
        self.phase = np.linspace(-math.pi, math.pi, points)
        gains = []
        for a in self.phase:
            x_ss, c = self.steady_state(np.array([math.sin(a), math.cos(a)]))
            A, B = jacobian(x_ss, c, self.params)
            k, _, _ = control.lqr(A, B, np.diag(q), np.array([[r]]))
            gains.append(np.asarray(k, dtype=np.float64)[0])
        self.gain_table = np.array(gains)

    def torque(self, x: Any, w: Any) -> Any:
        x_ss, c = self.steady_state(w)
        a = np.arctan2(w[..., 0], w[..., 1])
        k = np.stack([np.interp(a, self.phase, self.gain_table[:, i]) for i in range(4)], -1)
        return np.asarray(c - np.sum((x - x_ss) * k, axis=-1), dtype=np.float64)


def oscillation(quick: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """The nonlinear regulator in the paper's case: the error near t = 11 s for several dt
    and for the scheduled gain; the frozen-time linearisation along the steady state."""
    alpha, duration = 0.3, 20.0
    cases = [("fixed LQR", 0.01), ("fixed LQR", 0.005), ("fixed LQR", 0.001),
             ("scheduled LQR", 0.01)]  # fmt: skip
    if quick:
        cases = [("fixed LQR", 0.01), ("scheduled LQR", 0.01)]
    runs, curves = _error_runs(cases, ExosystemParams(alpha=alpha, amplitude=1.0), duration)
    nl = NonlinearRegulator()
    ts = np.linspace(0.0, duration, 201 if not quick else 21)
    frozen = _frozen_linearisation(nl, alpha, ts)
    amplification = {
        f"{h:g}": _amplification(nl, alpha, h)
        for h in ((0.01, 0.005, 0.001) if not quick else (0.01,))
    }
    mr = np.array(frozen["max_real"])
    i_peak = int(np.argmax(mr))
    summary = {
        "runs": runs,
        "frozen": frozen,
        "amplification_9_13": amplification,
        "most_unstable": {
            "t": float(ts[i_peak]),
            "real": float(mr[i_peak]),
            "imag": frozen["imag_at_max"][i_peak],
            "hz": frozen["imag_at_max"][i_peak] / (2 * math.pi),
        },
        "unstable_time": float(np.mean(mr > 0) * duration),
        "abs_g4_range": [float(min(frozen["abs_g4"])), float(max(frozen["abs_g4"]))],
        "abs_g4_at_most_unstable": frozen["abs_g4"][i_peak],
    }
    return summary, curves


def _error_runs(
    cases: list[tuple[str, float]], exo: ExosystemParams, duration: float
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Each (regulator, dt) from (1.3, 0.2): the error's size before, in and after the
    window 10-13 s and its peak frequency there; and the error curves for the figure."""
    runs: dict[str, Any] = {}
    curves: dict[str, Any] = {}
    for name, dt in cases:
        pol = NonlinearRegulator() if name == "fixed LQR" else ScheduledNonlinearRegulator()
        out = batched_closed_loop(
            pol, [[1.3, 0.2, 0.0, 0.0]], [list(PAPER_W0)], duration=duration, dt=dt, exo=exo
        )
        assert out.time is not None and out.state is not None and out.exo_state is not None
        t, e = out.time, out.state[0, :, 1] - out.exo_state[0, :, 1]
        win = (t >= 10.0) & (t < 13.0)
        before = (t >= 8.0) & (t < 10.0)
        ew = e[win] - e[win].mean()
        freq = np.fft.rfftfreq(ew.size, dt)[1:]
        peak = float(freq[np.argmax(np.abs(np.fft.rfft(ew))[1:])])
        runs[f"{name}, dt {dt:g}"] = {
            "max_error_8_10": float(np.abs(e[before]).max()),
            "max_error_10_13": float(np.abs(e[win]).max()),
            "rms_error_10_20": float(np.sqrt(np.mean(e[t >= 10.0] ** 2))),
            "peak_frequency_10_13_hz": peak,
        }
        curves[f"{name}, dt {dt:g}"] = (t, e)
    return runs, curves


def _sampled_loop(A: np.ndarray, B: np.ndarray, K: np.ndarray, h: float) -> np.ndarray:
    """The transition matrix of the loop sampled at ``h`` (zero-order hold of u = -K x)."""
    import scipy.linalg

    m = np.zeros((5, 5))
    m[:4, :4], m[:4, 4:] = A, B
    e_ = scipy.linalg.expm(m * h)
    return np.asarray(e_[:4, :4] - e_[:4, 4:] @ K[None, :])


def _frozen_linearisation(
    nl: NonlinearRegulator, alpha: float, ts: np.ndarray
) -> dict[str, list[float]]:
    """The frozen-time linearisation of the closed loop along x_ss(w(t)), u = c(w) - K (x -
    x_ss), at the times ``ts``: its most unstable eigenvalue, abs g4 and the spectral radius
    of the loop sampled at 0.01 and 0.001 s."""
    from controllers.regular_form import g4
    from pendubot_env.model import jacobian

    keys = ("max_real", "imag_at_max", "abs_g4", "rho_0.01", "rho_0.001")
    frozen: dict[str, list[float]] = {"t": ts.tolist(), **{k: [] for k in keys}}
    for t in ts:
        w = np.array([math.sin(alpha * t), math.cos(alpha * t)])
        x_ss, c = nl.steady_state(w)
        A, B = jacobian(x_ss, c, nl.params)
        ev = np.linalg.eigvals(A - B @ nl.K[None, :])
        i = int(np.argmax(ev.real))
        frozen["max_real"].append(float(ev.real[i]))
        frozen["imag_at_max"].append(float(abs(ev.imag[i])))
        frozen["abs_g4"].append(float(abs(g4(x_ss[1], nl.params))))
        for h in (0.01, 0.001):
            cl = _sampled_loop(A, B, nl.K, h)
            frozen[f"rho_{h:g}"].append(float(np.abs(np.linalg.eigvals(cl)).max()))
    return frozen


def _amplification(nl: NonlinearRegulator, alpha: float, h: float) -> float:
    """The largest gain of the linearised loop sampled at ``h`` over [9, 13] s: how much it
    amplifies a perturbation."""
    from pendubot_env.model import jacobian

    w_ = np.eye(4)
    for k in range(round(9.0 / h), round(13.0 / h)):
        w = np.array([math.sin(alpha * k * h), math.cos(alpha * k * h)])
        x_ss, c = nl.steady_state(w)
        A, B = jacobian(x_ss, c, nl.params)
        w_ = _sampled_loop(A, B, nl.K, h) @ w_
    return float(np.linalg.svd(w_, compute_uv=False)[0])


def plot_oscillation(summary: dict[str, Any], curves: dict[str, Any], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 5.6), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for name, (t, e) in curves.items():
        ax1.semilogy(t, np.abs(e) + 1e-12, lw=0.8, label=name)
    ax1.set_ylim(1e-6, 1.0)
    ax1.set_ylabel("|q2 - w2| (rad)")
    ax1.legend(fontsize=8, loc="upper right")
    ax1.set_title("Nonlinear regulator, paper's case: tracking error", fontsize=9)
    fr = summary["frozen"]
    ax2.plot(fr["t"], fr["max_real"], color="C3", label="largest real part of eig(A(w) - B(w) K)")
    ax2.axhline(0.0, color="k", lw=0.5)
    ax2.set_ylabel("1/s")
    ax3 = ax2.twinx()
    ax3.plot(fr["t"], fr["abs_g4"], color="C0", ls="--", label="|g4(x_ss(w))|")
    ax3.set_ylabel("|g4| (1/(kg m^2))")
    ax2.set_xlabel("t (s)")
    ax2.legend(fontsize=8, loc="upper left")
    ax3.legend(fontsize=8, loc="upper right")
    ax2.set_title("Frozen-time linearisation along the steady state x_ss(w(t))", fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)


def plot_grid(rows: list[dict[str, Any]], random: list[dict[str, Any]], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.0), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, tau in zip(axes, (4.0, "inf"), strict=True):
        for k, label in enumerate(dict.fromkeys(r["policy"] for r in rows)):
            rs = [r for r in rows if r["policy"] == label and r["tau_max"] == tau]
            g = [r["grid"] for r in rs]
            ax.plot(g, [r["fraction"] for r in rs], "o-", color=f"C{k}", label=label)
            rnd = [r for r in random if r["policy"] == label and r["tau_max"] == tau]
            if rnd:
                lo, hi = rnd[0]["ci"]
                ax.axhspan(lo, hi, color=f"C{k}", alpha=0.15)
        ax.set_xscale("log")
        ax.set_xlabel("grid points per axis")
        ax.set_title("tau_max = " + ("4 N m" if tau == 4.0 else "none"), fontsize=9)
    axes[0].set_ylabel("converged fraction")
    axes[0].legend(fontsize=8)
    fig.suptitle("Grid fraction against the grid (lines) and the random sample's Wilson 95 % "
                 "interval (bands), dt 0.01", fontsize=9)  # fmt: skip
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)


@dataclass
class Study:
    """One run of the study: its sizes (``--quick``: tiny), the policies, the maps kept for
    the figures and the phases, and the log's clock."""

    quick: bool
    t_start: float = field(default_factory=time.perf_counter)
    maps: dict[tuple[str, str, float, float], RoaMap] = field(default_factory=dict)

    def __post_init__(self) -> None:
        quick = self.quick
        self.grid = 5 if quick else 41
        self.fine = (3, 5) if quick else (11, 21, 41, 81, 161)
        self.n_random = 50 if quick else 2000
        self.dts = (0.01,) if quick else (0.01, 0.001)
        self.duration = 3.0 if quick else 10.0
        self.tail = 1.0 if quick else 2.0
        self.base: dict[str, Any] = {"duration": self.duration, "tail": self.tail,
                                     "threshold": 0.05}  # fmt: skip
        self.pols = policies()
        self.extra = scaled_baselines()

    def config(self) -> dict[str, Any]:
        return {
            "grid": self.grid, "duration": self.duration, "tail": self.tail, "threshold": 0.05,
            "alpha": 0.3, "q1_range": list(DEFAULT_Q1_RANGE), "q2_range": list(DEFAULT_Q2_RANGE),
            "dq_range": [-4.0, 4.0], "angles": [1.3, 0.2], "n_random": self.n_random,
            "scales": list(SCALES), "paper_st_gains": [-1.0, -1.5],
        }  # fmt: skip

    def log(self, msg: str) -> None:
        print(f"[{time.perf_counter() - self.t_start:7.1f} s] {msg}", flush=True)


def limit_rows(st: Study) -> list[dict[str, Any]]:
    """The (q1, q2) maps of every policy per dt and torque limit (kept in ``st.maps``)."""
    rows = []
    for dt in st.dts:
        for tau in (4.0, INF):
            for label, build in st.pols + st.extra:
                m = one_map(label, build, tau_max=tau, dt=dt, grid=st.grid, w0=PAPER_W0,
                            **st.base)  # fmt: skip
                st.maps["angles", label, tau, dt] = m
                rows.append(row(label, m))
                st.log(f"angles dt {dt:g} tau {tau:g} {label}: {m.fraction:.4f}")
    return rows


def random_rows(st: Study) -> list[dict[str, Any]]:
    """The random sample of starts of every policy per torque limit, with Wilson intervals."""
    rng = np.random.default_rng(0)
    x0 = np.zeros((st.n_random, 4))
    x0[:, 0] = rng.uniform(*DEFAULT_Q1_RANGE, st.n_random)
    x0[:, 1] = rng.uniform(*DEFAULT_Q2_RANGE, st.n_random)
    rows = []
    for tau in (4.0, INF):
        for label, build in st.pols + st.extra:
            limit = UNLIMITED_TORQUE if math.isinf(tau) else tau
            o = simulate_starts(build(0.01, limit), x0, PAPER_W0, dt=0.01, tau_max=tau,
                                **st.base)  # fmt: skip
            rows.append({"policy": label, "tau_max": tau_cell(tau), "dt": 0.01,
                         "n": st.n_random, "fraction": o.fraction,
                         "ci": list(o.interval()), "seconds": o.seconds})  # fmt: skip
            st.log(f"random tau {tau:g} {label}: {o.fraction:.4f} {o.interval()}")
    return rows


def grid_rows(st: Study) -> list[dict[str, Any]]:
    """The shown policies' fraction against the points per axis."""
    rows = []
    for tau in (4.0, INF):
        for label, build in st.pols:
            if label not in SHOWN:
                continue
            for g in st.fine:
                m = one_map(label, build, tau_max=tau, dt=0.01, grid=g, w0=PAPER_W0, **st.base)
                rows.append(row(label, m))
            st.log(f"grid tau {tau:g} {label}: done")
    return rows


def velocity_rows(st: Study) -> list[dict[str, Any]]:
    """The (dq1, dq2) maps at the paper's angles (kept in ``st.maps``)."""
    rows = []
    for tau in (4.0, INF):
        for label, build in st.pols:
            m = one_map(label, build, tau_max=tau, dt=0.01, grid=st.grid, w0=PAPER_W0,
                        plane="velocities", dq1_range=(-4.0, 4.0), dq2_range=(-4.0, 4.0),
                        **st.base)  # fmt: skip
            st.maps["velocities", label, tau, 0.01] = m
            rows.append(row(label, m))
            st.log(f"velocities tau {tau:g} {label}: {m.fraction:.4f}")
    return rows


def phase_rows(st: Study) -> list[dict[str, Any]]:
    """The (q1, q2) maps at the four quarter phases of the reference (the paper's phase from
    ``st.maps``)."""
    rows = []
    for phase, w0 in PHASES.items():
        for tau in (4.0, INF):
            for label, build in st.pols:
                got = st.maps.get(("angles", label, tau, 0.01)) if w0 == PAPER_W0 else None
                m = (
                    got
                    if got is not None
                    else one_map(label, build, tau_max=tau, dt=0.01, grid=st.grid, w0=w0, **st.base)
                )
                rows.append(row(label, m, phase=phase))
            st.log(f"phase {phase}, tau {tau:g}: done")
    return rows


def plot_figures(st: Study, res: dict[str, Any], curves: dict[str, Any], out: Path) -> None:
    """The four figures: the two planes' maps, the grid study, the oscillation."""
    shown = [(lab, tau) for tau in (4.0, INF) for lab in SHOWN]
    for plane, name in (("angles", "roa_angles.png"), ("velocities", "roa_velocities.png")):
        ms = [st.maps[plane, lab, tau, 0.01] for lab, tau in shown]
        labels = [f"{lab}, " + ("4 N m" if tau == 4.0 else "no limit") for lab, tau in shown]
        where = "(q1, q2), velocities 0" if plane == "angles" else "(dq1, dq2) at (1.3, 0.2)"
        plot_maps(
            ms, out / name, mark=(1.3, 0.2) if plane == "angles" else (0.0, 0.0),
            labels=labels,
            title=f"Region of attraction over {where}: w0 = (0, 1), dt 0.01 s, 10 s; converged "
                  "(white contour) = tail RMS < 0.05 rad; grey = terminated",
        )  # fmt: skip
    plot_grid(res["grid"], res["random"], out / "roa_grid.png")
    plot_oscillation(res["oscillation"], curves, out / "nlr_oscillation.png")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/roa_study")
    parser.add_argument("--quick", action="store_true", help="tiny grids (seconds)")
    args = parser.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    args.out.mkdir(parents=True, exist_ok=True)
    st = Study(args.quick)
    prov = provenance(" ".join(["python -m benchmarks.roa_study", *argv]))
    res: dict[str, Any] = {"config": st.config()}
    res["limits"] = limit_rows(st)
    res["random"] = random_rows(st)
    res["grid"] = grid_rows(st)
    res["velocities"] = velocity_rows(st)
    res["phases"] = phase_rows(st)
    res["oscillation"], curves = oscillation(args.quick)
    st.log("oscillation: done")
    plot_figures(st, res, curves, args.out)
    res["provenance"] = {**prov, "wall_seconds": round(time.perf_counter() - st.t_start, 1)}
    with atomic_path(args.out / "results.json") as tmp:
        tmp.write_text(json.dumps(res, indent=1) + "\n")
    st.log(f"wrote {args.out}/results.json and 4 figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
