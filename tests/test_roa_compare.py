"""Region-of-attraction maps (agents.evaluation.roa) and ``pendubot compare``
(agents.evaluation.compare)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from agents.cli import main
from agents.evaluation.compare import SUMMARY_COLUMNS, compare, plot_bars
from agents.evaluation.roa import (
    RoaMap,
    check_tau_max,
    plot_maps,
    region_of_attraction,
    simulate_starts,
    wilson_interval,
    write_maps,
)
from agents.evaluation.suite import Suite, quick_suite
from agents.policies.registry import POLICY_NAMES


def test_roa_marks_the_papers_start_and_the_far_corners() -> None:
    """A 3x3 grid centred on the paper's start (1.3, 0.2): the expert converges there
    (Fig. 2); zero torque converges nowhere."""
    kw = {"grid": 3, "q1_range": (1.0, 1.6), "q2_range": (-0.1, 0.5), "duration": 8.0}
    m = region_of_attraction("expert", **kw)  # type: ignore[arg-type]
    assert m.converged.shape == (3, 3)
    assert m.q1[1] == pytest.approx(1.3) and m.q2[1] == pytest.approx(0.2)
    assert m.converged[1, 1]
    assert not np.any(m.converged & m.terminated)
    z = region_of_attraction("zero", **kw)  # type: ignore[arg-type]
    assert not z.converged.any() and z.terminated.all() and z.fraction == 0.0


def test_roa_rows_are_q2_and_columns_q1() -> None:
    """Orientation: a start far from the converging band (q1 + q2 near pi/2) falls. The
    grid's (row j, column i) is (q2[j], q1[i]); check it against a direct one-point map."""
    m = region_of_attraction("expert", grid=2, q1_range=(1.3, 2.9), q2_range=(0.2, 1.4),
                             duration=4.0)  # fmt: skip
    for j, q2 in enumerate(m.q2):
        for i, q1 in enumerate(m.q1):
            one = region_of_attraction(
                "expert", grid=2, q1_range=(q1, q1 + 1e-3), q2_range=(q2, q2 + 1e-3),
                duration=4.0,
            )  # fmt: skip
            assert one.terminated[0, 0] == m.terminated[j, i]


def test_roa_validation() -> None:
    with pytest.raises(ValueError, match="q1_range"):
        region_of_attraction("expert", q1_range=(-0.5, 1.0))
    with pytest.raises(ValueError, match="q2_range"):
        region_of_attraction("expert", q2_range=(0.5, 0.1))
    with pytest.raises(ValueError, match="tail"):
        region_of_attraction("expert", duration=1.0, tail=2.0)
    with pytest.raises(ValueError, match="grid"):
        region_of_attraction("expert", grid=1)


def test_roa_save_and_plot(tmp_path: Path) -> None:
    m = region_of_attraction("expert", grid=3, duration=3.0, tail=1.0)
    m.save(tmp_path / "m.npz")
    d = np.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(d["converged"], m.converged)
    assert str(d["policy"]) == "expert"
    plot_maps([m, m], tmp_path / "m.png", mark=(1.3, 0.2))
    assert (tmp_path / "m.png").stat().st_size > 10_000
    assert isinstance(m, RoaMap)


def _small_suite() -> Suite:
    """One condition of each category of the quick suite, 11 s (window [10, 11] s)."""
    q = quick_suite()
    picked = [next(c for c in q.conditions if c.category == cat)
              for cat in ("nominal", "reference", "plant")]  # fmt: skip
    return Suite("test", 11.0, q.dt, tuple(picked))


@pytest.mark.slow
def test_compare_writes_tables_plots_and_suite(tmp_path: Path) -> None:
    suite = _small_suite()
    rows = compare(["expert", "zero"], suite=suite, out=tmp_path, grid=3, progress=False)
    names = {"summary.md", "summary.csv", "results.csv", "suite.json", "tracking.png",
             "metrics.png", "roa_all.png", "roa_expert.png", "roa_zero.npz"}  # fmt: skip
    assert names <= {p.name for p in tmp_path.iterdir()}
    for png in ("tracking.png", "metrics.png", "roa_all.png", "roa_expert.png"):
        _check_edges_blank(tmp_path / png)  # the fixed layouts fit their text
    by = {r["policy"]: r for r in rows}
    assert by["expert"]["success_nominal"] == 1.0
    assert by["zero"]["success_nominal"] == 0.0 and by["zero"]["roa_fraction"] == 0.0
    with (tmp_path / "summary.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert [r["policy"] for r in table] == ["expert", "zero"]
    assert list(table[0]) == list(SUMMARY_COLUMNS)
    with (tmp_path / "results.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 2 * len(suite.conditions)
    written = json.loads((tmp_path / "suite.json").read_text())
    assert written["suite_version"] == "test"
    assert set(written["policies"]) == {"expert", "zero"}
    assert written["versions"]["numpy"] == np.__version__


def test_cli_compare_quick(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["compare", "--quick", "--policy", "zero", "--grid", "0",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code == 0
    assert "| zero | 0 | 0 | 0 |" in capsys.readouterr().out
    assert not list(tmp_path.glob("roa_*"))


def test_cli_roa(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["roa", "--policy", "zero", "--grid", "3", "--duration", "3",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code == 0
    assert "| zero | 0 |" in capsys.readouterr().out  # converges nowhere
    assert (tmp_path / "roa_zero.png").is_file() and (tmp_path / "roa.md").is_file()


def test_cli_roa_bad_tail(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["roa", "--policy", "zero", "--grid", "3", "--duration", "1"]) == 2
    assert "tail must be shorter" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["compare", "roa", "robustness"])
def test_policy_option_is_the_same_everywhere(command: str) -> None:
    """``--policy a b`` and ``--policy a --policy b`` both work, for every subcommand."""
    from agents.cli import build_parser

    args = build_parser(command).parse_args(
        [command, "--policy", "expert", "zero", "--policy", "x"]
    )
    assert args.policy == ["expert", "zero", "x"]


@pytest.mark.slow
def test_cli_imports_only_the_command_it_runs() -> None:
    """``pendubot reproduce`` must not import torch or SB3 (they are the optional ``rl``
    extra, and slow to import): the parser imports the chosen subcommand's module only."""
    import subprocess
    import sys

    probe = (
        "import sys\n"
        "from agents.cli import build_parser\n"
        "build_parser('reproduce').parse_args(['reproduce'])\n"
        "print('torch' in sys.modules, 'stable_baselines3' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True)  # fmt: skip
    assert out.stdout.split() == ["False", "False"]
    help_out = subprocess.run(
        [sys.executable, "-m", "agents.cli", "--help"], capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    for name in ("reproduce", "evaluate", "compare", "roa", "robustness", "train"):
        assert name in help_out.stdout


# ------------------------------------------------------------------ the ROA study
def test_tau_max_inf_applies_the_unsaturated_law() -> None:
    """A start far from the band, where block control asks for more than 4 N m: with the limit
    lifted the first torque is the law's own value (float32 observation: 1e-5 relative), with
    4 N m it is cut at 4."""
    from controllers.baselines import BlockControl

    x0 = np.array([[1.0, -0.5, 0.0, 0.0]])
    w0 = np.array([0.0, 1.0])
    tau0 = float(BlockControl().torque(x0, w0[None, :])[0])
    assert abs(tau0) > 4.0  # the case is worth testing
    free = simulate_starts("block-control", x0, w0, duration=0.02, tail=0.01, tau_max=np.inf)
    assert free.peak_torque[0] >= abs(tau0) * (1 - 1e-5)
    cut = simulate_starts("block-control", x0, w0, duration=0.02, tail=0.01)
    assert cut.peak_torque[0] == pytest.approx(4.0)


def test_tau_max_validation() -> None:
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="tau_max must be > 0"):
            check_tau_max(bad)
    with pytest.raises(TypeError):
        check_tau_max("4")
    with pytest.raises(ValueError, match="units of tau_max"):
        check_tau_max(float("inf"), ["expert", "ppo:model.zip"])
    assert check_tau_max(float("inf"), list(POLICY_NAMES)) == float("inf")
    assert check_tau_max(None) is None


@pytest.mark.parametrize(
    ("value", "message"),
    [("-1", "tau_max must be > 0"), ("nan", "tau_max must be > 0"), ("0", "tau_max must be > 0")],
)
def test_cli_roa_bad_tau_max_is_exit_2(
    value: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    assert main(["roa", "--policy", "zero", "--tau-max", value, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()  # nothing written


def test_cli_roa_inf_for_an_sb3_agent_is_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    from agents.policies.sb3_models import shipped_agents

    name = next(iter(shipped_agents()))
    assert main(["roa", "--policy", f"shipped:{name}", "--tau-max", "inf"]) == 2
    assert "units of tau_max" in capsys.readouterr().err


def test_cli_roa_without_a_torque_limit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["roa", "--policy", "block-control", "--grid", "3", "--duration", "3",
                 "--tau-max", "inf", "--out", str(tmp_path)])  # fmt: skip
    assert code == 0
    assert "no torque limit" in capsys.readouterr().out
    d = np.load(tmp_path / "roa_block-control.npz")
    assert float(d["tau_max"]) == np.inf


def test_wilson_interval_published_values() -> None:
    """Wilson (1927) 95 % intervals: 5/10 -> [0.2366, 0.7634], 0/10 -> [0, 0.2775]
    (closed form z^2 / (n + z^2) for the upper bound of 0 successes)."""
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(1.96**2 / (10 + 1.96**2), rel=1e-12)
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_velocity_plane_starts_at_the_papers_angles() -> None:
    """The (dq1, dq2) plane: row j, column i is the start (1.3, 0.2, dq1[i], dq2[j]); the
    centre (zero velocities) is the paper's case, which the expert tracks."""
    m = region_of_attraction("expert", grid=3, plane="velocities", dq1_range=(-1.0, 1.0),
                             dq2_range=(-2.0, 2.0), duration=4.0, tail=1.0)  # fmt: skip
    assert m.plane == "velocities" and m.fixed == (1.3, 0.2)
    assert m.converged[1, 1]
    j, i = 2, 0  # dq2 = 2, dq1 = -1
    one = simulate_starts("expert", [[1.3, 0.2, m.q1[i], m.q2[j]]], (0.0, 1.0), duration=4.0,
                          tail=1.0)  # fmt: skip
    assert one.converged[0] == m.converged[j, i]
    assert one.rms_tail[0] == m.rms_tail[j, i] or (
        np.isnan(one.rms_tail[0]) and np.isnan(m.rms_tail[j, i])
    )
    with pytest.raises(ValueError, match="plane"):
        region_of_attraction("expert", plane="torques")
    with pytest.raises(ValueError, match="angles"):
        region_of_attraction("expert", plane="velocities", angles=(1.3, 2.0))


def test_a_policy_object_needs_a_name() -> None:
    from controllers.policy import SuperTwistingExpert

    with pytest.raises(TypeError, match="name"):
        region_of_attraction(SuperTwistingExpert(), grid=2)


def test_peak_torque_is_what_the_start_got_while_it_ran() -> None:
    """The policy asks for 0.25 x 4 N m inside the admissible region and the full 4 N m
    outside, i.e. only on the frozen state of a start that fell: never applied, so not in
    the peak (the first start falls before the second)."""

    class GentleThenHard:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            inside = (np.abs(obs[:, 1]) < np.pi / 2) & (np.abs(obs[:, 0] - np.pi / 2) < np.pi / 2)
            return np.where(inside, 0.25, 1.0).astype(np.float32)[:, None], state

    x0 = [[1.0, 1.3, 0.0, 0.0], [np.pi / 2, 0.0, 0.0, 0.0]]
    out = simulate_starts(GentleThenHard(), x0, (0.0, 0.01), duration=1.0, tail=0.5)
    assert out.terminated.all()
    np.testing.assert_array_equal(out.peak_torque, [1.0, 1.0])


def test_maps_computed_together_are_the_maps_computed_alone() -> None:
    """``run_maps(together=True)`` (compare's: every map in one closed loop): the controllers'
    maps to the bit, the SB3 agent's to the float32 rounding of its batch products (the same
    starts converge and terminate; tail RMS within 1e-3 relative, as
    tests/test_batch_rollout.py states for a compacted loop), zero torque's all fallen."""
    from agents.evaluation.roa import run_maps

    names = ["expert", "zero", "block-control", "shipped:bc+ppo"]
    kw = {"grid": 8, "out": None, "duration": 3.0, "dt": 0.01, "w0": (0.0, 1.0), "tail": 1.0,
          "progress": False}  # fmt: skip
    together = run_maps(names, together=True, **kw)  # type: ignore[arg-type]
    alone = run_maps(names, **kw)  # type: ignore[arg-type]
    assert [m.policy for m in together] == names
    for a, b in zip(together, alone, strict=True):
        np.testing.assert_array_equal(a.converged, b.converged, err_msg=a.policy)
        np.testing.assert_array_equal(a.terminated, b.terminated, err_msg=a.policy)
        if a.policy.startswith("shipped:"):
            np.testing.assert_allclose(a.rms_tail, b.rms_tail, rtol=1e-3, atol=0)
        else:
            np.testing.assert_array_equal(a.rms_tail, b.rms_tail, err_msg=a.policy)
            np.testing.assert_array_equal(a.peak_torque, b.peak_torque, err_msg=a.policy)
    assert together[1].terminated.all() and 0 < together[0].fraction < 1


@pytest.mark.parametrize(("plane", "panels"), [("angles", 1), ("velocities", 1), ("angles", 5)])
def test_map_figures_keep_their_text_inside(tmp_path: Path, plane: str, panels: int) -> None:
    """The fixed layout of ``plot_maps``: nothing drawn reaches the figure's edge (a clipped
    title, label or tick label would: the title of a one-map figure is wrapped to its width),
    for one map of each plane (the velocity plane's x label is the longest) and 5 maps (4
    across, an empty slot)."""
    m = region_of_attraction("zero", grid=3, duration=1.0, tail=0.5, plane=plane)
    maps = [m] * panels
    plot_maps(maps, tmp_path / "m.png", mark=(1.3, 0.2), labels=["bc+dagger (shipped)"] * panels)
    _check_edges_blank(tmp_path / "m.png")


def _synthetic_map(policy: str, seed: int, plane: str = "angles", share: float = 0.5) -> RoaMap:
    """A 7x7 map of random values, no simulation: ``share`` of the starts converge."""
    rng = np.random.default_rng(seed)
    rms = 10.0 ** rng.uniform(-5.0, 0.0, size=(7, 7))
    terminated = rng.uniform(size=(7, 7)) < 0.2
    converged = ~terminated & (rng.uniform(size=(7, 7)) < share)
    rms[terminated] = np.nan
    fixed = (0.0, 0.0) if plane == "angles" else (1.3, 0.2)
    return RoaMap(policy, np.linspace(0.5, 2.5, 7), np.linspace(-1.0, 1.0, 7), (0.0, 1.0),
                  converged, terminated, rms, 10.0, 0.01, 2.0, 0.05, 1.0, plane, fixed, 4.0,
                  np.zeros((7, 7)))  # fmt: skip


def test_write_maps_draws_each_map_as_plot_maps_does_to_the_byte(tmp_path: Path) -> None:
    """write_maps draws the one-map figures into one reused figure while their frame is the
    same: each PNG is the bytes of plot_maps' new figure for that map, whatever the map
    before it drew (a boundary, or none where every start converges; another plane, which
    needs a figure of its own)."""
    from agents.outputs import OutputDir

    maps = [
        _synthetic_map("expert", 1),
        _synthetic_map("zero", 2, share=0.0),  # no boundary: the previous one must go
        _synthetic_map("first-order-smc", 3, share=0.9),
        _synthetic_map("block-control", 4, plane="velocities"),
        _synthetic_map("linear-regulator", 5, plane="velocities", share=0.3),
        _synthetic_map("nonlinear-regulator", 6),
    ]
    target = OutputDir(tmp_path / "out", command="roa")
    with target:
        names = write_maps(maps, target)
    pngs = [n for n in names if n.endswith(".png") and n != "roa_all.png"]
    assert len(pngs) == len(maps)
    for m, name in zip(maps, pngs, strict=True):
        alone = tmp_path / f"alone_{name}"
        plot_maps([m], alone, mark=(1.3, 0.2), labels=[name[4:-4]])
        assert (tmp_path / "out" / name).read_bytes() == alone.read_bytes(), name
    plot_maps(maps, tmp_path / "all.png", mark=(1.3, 0.2), labels=[n[4:-4] for n in pngs])
    assert (tmp_path / "out" / "roa_all.png").read_bytes() == (tmp_path / "all.png").read_bytes()


def _check_edges_blank(path: Path) -> None:
    """Nothing drawn within 3 pixels of the PNG's edge (a clipped text would be), and
    something drawn inside."""
    from PIL import Image

    px = np.asarray(Image.open(path).convert("L"))
    edge = np.concatenate([px[:3].ravel(), px[-3:].ravel(), px[:, :3].ravel(), px[:, -3:].ravel()])
    assert edge.min() == 255, f"{path.name}: something drawn at the figure's edge"
    assert px.min() < 100


def test_the_bar_charts_make_room_for_long_policy_labels(tmp_path: Path) -> None:
    """``metrics.png``'s fixed layout: its rotated tick labels (the policies) fit below each
    panel and, the first, left of it, for the labels of this package and for long ones."""
    keys = [c for c in SUMMARY_COLUMNS if c not in ("policy", "seconds")]
    rows = [{"policy": name, **{k: 0.5 + 0.1 * i for k in keys}}
            for i, name in enumerate(["expert", "bc+dagger (shipped)", "zero"])]  # fmt: skip
    plot_bars(rows, tmp_path / "short.png")
    _check_edges_blank(tmp_path / "short.png")
    rows[0]["policy"] = "ppo (a_rather_long_run_directory_name_for_a_label)"
    rows[2]["policy"] = "sac (another_long_experiment_directory_name)"
    plot_bars(rows, tmp_path / "long.png")
    _check_edges_blank(tmp_path / "long.png")
