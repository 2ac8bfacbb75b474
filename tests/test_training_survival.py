"""The training-survival table of a sweep (benchmarks/training_survival.py), on a crafted sweep
directory whose shares and medians are counted by hand below."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import training_survival as ts

HEADER = '#{"t_start": 0.0, "env_id": "PendubotTrack-v2"}\n'


def _run(root: Path, algo: str, seed: int, episodes: list[tuple[int, float, str]], curve) -> None:
    run = root / algo / f"s{seed}"
    run.mkdir(parents=True)
    lines = ["r,l,t,termination_reason"]
    lines += [f"{r},{n},0.0,{reason}" for n, r, reason in episodes]
    (run / "monitor.csv").write_text(HEADER + "\n".join(lines) + "\n")
    (run / "eval_curve.json").write_text(json.dumps(curve))
    (run / "result.json").write_text("{}")


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    (tmp_path / "sweep.json").write_text(json.dumps({"algos": ["a", "b"]}))
    curve = [{"env_steps": 100, "terminated_rate": 1.0}, {"env_steps": 200, "terminated_rate": 0.5}]
    # seed 0: bin 0 (steps 1-100) holds the episodes ending at 40, 80, 100; bin 1 the one ending
    # at 200 (length 100, the time limit)
    _run(tmp_path, "a", 0, [(40, 4.0, "q1_bound"), (40, 2.0, "q2_bound"), (20, 3.0, "")]
         + [(100, 9.0, "")], curve)  # fmt: skip
    # seed 1: bin 0 holds one episode of 100 steps ending at q1_bound, bin 1 one at the limit
    _run(tmp_path, "a", 1, [(100, 1.0, "q1_bound"), (100, 7.0, "")], curve[:1])
    # a seed without result.json is unfinished and left out
    (tmp_path / "a" / "s2").mkdir()
    return tmp_path


def test_the_shares_and_medians_are_the_hand_counted_ones(sweep: Path) -> None:
    runs = [ts.bin_run(ts.read_monitor(p / "monitor.csv"), json.loads((p / "eval_curve.json")
            .read_text()), 100) for p in ts.complete_runs(sweep, "a")]  # fmt: skip
    assert [p.name for p in ts.complete_runs(sweep, "a")] == ["s0", "s1"]
    assert runs[0][0]["time_limit"] == pytest.approx(1 / 3)
    assert runs[0][0]["q1_bound"] == pytest.approx(1 / 3)
    assert runs[0][0]["mean_return"] == pytest.approx(3.0)
    assert runs[0][1] == {
        "episodes": 1.0, "time_limit": 1.0, "mean_return": 9.0, "q2_bound": 0.0,
        "q1_bound": 0.0, "eval_fell": 0.5,
    }  # fmt: skip
    rows = ts.summarise(runs)
    assert [r["bin"] for r in rows] == [0, 1]
    # bin 0: time-limit shares 1/3 and 0 -> median 1/6; q1 shares 1/3 and 1 -> median 2/3
    assert rows[0]["time_limit"]["median"] == pytest.approx(1 / 6)
    assert rows[0]["q1_bound"] == {"median": pytest.approx(2 / 3), "min": pytest.approx(1 / 3),
                                   "max": 1.0}  # fmt: skip
    # bin 1: seed 1's curve has no evaluation there, so the evaluation column is seed 0's alone
    assert rows[1]["eval_fell"] == {"median": 0.5, "min": 0.5, "max": 0.5}


def test_the_command_prints_the_table_and_writes_the_record(sweep: Path, capsys) -> None:
    out = sweep / "survival.json"
    assert ts.main(["--sweep", str(sweep), "--bin", "100", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| a | 0-0.0001 M | 2 | 0.17 [0.00, 0.33] |" in printed
    record = json.loads(out.read_text())
    assert record["bin"] == 100 and list(record["algos"]) == ["a"]  # "b" has no finished run


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--bin", "0"], "--bin: a positive number"),
        (["--algos", "c"], "--algos: ['c'] are not in"),
        (["--until", "10", "--bin", "100"], "--until: at least one bin"),
    ],
)
def test_bad_arguments_are_one_line_errors(sweep: Path, capsys, args, message) -> None:
    with pytest.raises(SystemExit) as exc:
        ts.main(["--sweep", str(sweep), *args])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_a_directory_without_sweep_json_is_refused(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        ts.main(["--sweep", str(tmp_path)])
    assert exc.value.code == 2
    assert "is not a sweep directory" in capsys.readouterr().err
