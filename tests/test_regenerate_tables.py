"""The generated tables of ``docs/performance.md``, ``docs/notebooks.md`` and ``docs/rl.md``
(``python -m benchmarks.regenerate_docs``): the slow ones rendered from small fixture results files,
a block not yet measured, and a stale cheap table failing ``--check``.

No benchmark is run here: the fixtures stand for the results files the benchmarks write.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import bench_notebooks, ppo_variants, tune_study
from benchmarks import provenance as bp
from benchmarks import regenerate_docs as rd
from benchmarks.tables import notebooks, performance
from benchmarks.tables import rl as rl_tables
from benchmarks.tables import sweep as sweep_tables
from benchmarks.tables.common import PENDING, PROVENANCE, pending_line, provenance_line

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = [sys.executable, "-m", "benchmarks.regenerate_docs"]

PROV = {"date": "2026-12-18", "commit": "abc1234", "command": "python -m benchmarks.x",
        "cpu_affinity": [1], "load_average": 2.5, "wall_seconds": 61.0}  # fmt: skip


def _run(root: Path, name: str, *args: str) -> subprocess.CompletedProcess[str]:
    cmd = [*SCRIPT, *args, "--only", name, "--root", str(root)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)


def _doc_root(tmp_path: Path, doc: str) -> Path:
    (tmp_path / "docs").mkdir()
    shutil.copy(ROOT / "docs" / doc, tmp_path / "docs" / doc)
    return tmp_path


def _write(root: Path, rel: str, data: dict) -> None:
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))


def _block(text: str, name: str) -> str:
    m = rd._block(name).search(text)
    assert m is not None
    return m.group(2)


@pytest.mark.slow
def test_a_stale_returns_table_fails_check_and_the_rewrite_gives_the_docs(tmp_path):
    """rl-returns-v2 (cheap, deterministic, checked in CI): one wrong number is stale; the
    rewrite restores exactly the committed docs/rl.md (so the committed table is current)."""
    root = _doc_root(tmp_path, "rl.md")
    doc = root / "docs" / "rl.md"
    text = doc.read_text()
    block = _block(text, "rl-returns-v2")
    assert "| 40.3 |" in block
    doc.write_text(text.replace(block, block.replace("| 40.3 |", "| 41.3 |")))
    stale = _run(root, "rl-returns-v2", "--check")
    assert stale.returncode == 1 and "rl-returns-v2" in stale.stderr
    assert _run(root, "rl-returns-v2").returncode == 0
    assert doc.read_text() == (ROOT / "docs" / "rl.md").read_text()


def test_vector_table_renders_the_floors_from_the_results():
    res = {
        "provenance": PROV,
        "rows": [["batched VectorEnv N=4096", "5,000,000", "6,000,000", "6,500,000"],
                 ["first reset+step, warm cache (s)", "0.330", "", ""]],
        "floors": {"rate_4096_wall": 5.0e6, "rate_4096_cpu": 8.2e6, "ratio": 199.9},
    }  # fmt: skip
    text = performance.performance_vector(res)
    assert "| batched VectorEnv N=4096 | 5,000,000 | 6,000,000 | 6,500,000 |" in text
    assert "| first reset+step, warm cache (s) | 0.330 | - | - |" in text
    assert "| >= 8M env-steps/s, wall clock | 5.00M | **no** |" in text
    assert "| >= 8M env-steps/s, CPU time | 8.20M | yes |" in text
    assert "| >= 200x `SyncVectorEnv` | 199.9x | **no** |" in text
    assert "load average 2.5 at the start" in text and "shared the core" in text


def _command_row(command, tree, wall, cpu, load):
    return {"command": command, "tree": tree, "runs": 1, "median_s": wall, "min_s": wall,
            "max_s": wall, "cpu_s": cpu, "load_average": load,
            "date": PROV["date"], "commit": PROV["commit"]}  # fmt: skip


def test_commands_table_gives_wall_and_cpu_before_and_after_and_each_verdict(monkeypatch):
    """Rows of two sessions: the verdict follows the wall clock against each target (30 s
    for compare, none for roa), and each number is the one of its row (no before.json)."""
    monkeypatch.setattr(performance, "_before", lambda rel: None)
    rows = [_command_row("compare", "this", 41.5, 38.2, 1.0),
            _command_row("roa", "this", 12.25, 11.5, 2.0),
            _command_row("roa", "other", 30.0, 28.75, 2.0)]  # fmt: skip
    text = performance.performance_commands({"provenance": PROV, "rows": rows})
    compare = next(line for line in text.splitlines() if line.startswith("| `compare`"))
    roa = next(line for line in text.splitlines() if line.startswith("| `roa`"))
    assert "| 41.5 |" in compare and "| 38.2 |" in compare and "**not met**" in compare
    assert roa.split("|")[3:7] == [" 30.0 ", " 12.2 ", " 28.8 ", " 11.5 "]
    assert roa.rstrip().endswith("|  |")  # no target for roa
    assert "| - | 41.5 | - | 38.2 | - / 1.0 |" in compare  # no before row: dashes, no nan
    quick = [_command_row("compare", "this", 29.0, 28.0, 1.0)]
    fast = performance.performance_commands({"provenance": PROV, "rows": quick})
    assert "<= 30 s: met" in fast


def test_commands_merge_keeps_the_rows_of_commands_not_measured(tmp_path):
    from benchmarks.bench_commands import merged_rows

    path = tmp_path / "results.json"
    old = [
        _command_row("compare", "this", 50.0, 45.0, 3.0),
        _command_row("roa", "this", 20.0, 19.0, 3.0),
    ]
    path.write_text(json.dumps({"rows": old}))
    new = [_command_row("roa", "this", 10.0, 9.0, 1.0)]
    prov = {**PROV, "date": "2026-12-24", "commit": "def5678"}
    rows = merged_rows(path, new, prov)
    assert [(r["command"], r["median_s"]) for r in rows] == [("compare", 50.0), ("roa", 10.0)]
    assert rows[1]["commit"] == "def5678" and rows[0]["commit"] == PROV["commit"]


def test_step_profile_table_gives_ns_per_env_step_and_shares():
    res = {"num_envs": 1000, "reps": 10, "provenance": PROV,
           "rows": [["whole `step`", 200.0], ["info()", 50.0]]}  # fmt: skip
    text = performance.performance_step_profile(res)
    assert "| whole `step` | 200 | 200.0 | 100 % |" in text  # 200 us / 1000 envs = 200 ns
    assert "| info() | 50 | 50.0 | 25 % |" in text
    assert "| env-steps/s | 5,000,000 | | |" in text


def test_notebook_durations_are_read_from_pytests_output():
    line = "21.03s call     tests/test_notebooks.py::test_runs_in_quick_mode[03_rl_vs_expert.ipynb]"
    m = bench_notebooks._DURATION.match(line)
    assert m is not None and m.groups() == ("21.03", "03_rl_vs_expert.ipynb")
    assert bench_notebooks._DURATION.match(line.replace("call", "setup")) is None


def test_notebook_table_says_which_column_was_not_measured(tmp_path):
    """A column missing from the results is a dash and a line naming its command."""
    res = {"provenance": PROV, "columns": {
        "quick": {"provenance": PROV, "seconds": {"01_environment.ipynb": 8.46}},
        "full": {"provenance": PROV, "seconds": {"01_environment.ipynb": 43.0}}}}  # fmt: skip
    text = notebooks.notebooks_runtime(res)
    assert "| 01 | 8.5 | - | 43.0 |" in text
    assert (
        "quick, in the whole suite: not measured (`python -m benchmarks.bench_notebooks "
        "--columns suite`)"
    ) in text
    assert "full mode: 2026-12-18, commit abc1234" in text


def _variants_results(jobs: dict) -> dict:
    nominal = {"episodes": 17, "success_rate": 0.9412, "rms_error_median": 0.01953}
    cat = {"episodes": 32, "success_rate": 0.34375, "rms_error_median": "inf"}
    suite = {"nominal": nominal, "reference": cat, "plant": cat}
    out = {}
    for key, wall in jobs.items():
        out[key] = {"provenance": PROV, "wall_s": wall, "env_steps_per_s": 23456.0,
                    "env_steps": 3014656, "best_env_steps": 2410000, "best": suite,
                    "final": suite}  # fmt: skip
    return {"provenance": PROV, "jobs": out, "expert": {"provenance": PROV, "suite": suite}}


def test_default_run_table_renders_measured_seeds_and_names_the_missing_ones():
    res = _variants_results({"v1-default:0": 136.5})
    text = rl_tables._default_runs("v1-default")(res)
    assert "| 0 | 136 | 23,456 | best (2.41M) | 0.94 | 0.0195 | 0.34 | 0.34 |" in text
    assert "| | | | final | 0.94 | 0.0195 | 0.34 | 0.34 |" in text
    cmd = "`python -m benchmarks.ppo_variants --table v1-default --variants v1-default --seeds 1`"
    assert f"| 1 | not measured yet: {cmd} |" in text
    assert "| expert | | | | 0.94 | 0.0195 | 0.34 | 0.34 |" in text
    prov = rl_tables._variants_provenance(res)
    line = provenance_line(prov)
    assert PROVENANCE.match(line), line
    assert "1 run measured 2026-12-18 at commit abc1234, load average 2.5 at the start" in line


def test_variants_table_joins_the_seeds_of_a_variant():
    res = _variants_results({f"v2-target-kl:{s}": 100.0 for s in (0, 1, 2)})
    text = rl_tables.variants_table(res)
    assert "| `target_kl` 0.01 | 0 / 1 / 2 | 0.94 / 0.94 / 0.94 |" in text
    assert "| `log_std_init` -1 (v1's) | 2 | not measured yet:" in text


def test_stable_table_counts_the_final_models_at_the_target_and_their_iqm():
    res = _variants_results({f"v2-stable-lin:{s}": 100.0 for s in (0, 1, 2)})
    rates = (0.0, 1.0, 0.9412)
    for s, rate in enumerate(rates):
        job = res["jobs"][f"v2-stable-lin:{s}"]
        job["final"] = {
            **job["final"],
            "nominal": {**job["final"]["nominal"], "success_rate": rate},
        }
    text = rl_tables.stable_table(res)
    lo, hi = ppo_variants.iqm_ci(rates)
    assert (
        f"| lr linear from 9.7e-4 to 0 | 0 / 1 / 2 | 0.00 / 1.00 / 0.94 | **2** of 3 | "
        f"0.65 [{lo:.2f}, {hi:.2f}] | 0.0195 | 0.34 | 0.34 | 0.94 / 0.94 / 0.94 |"
    ) in text
    assert "| `log_std_init` -1 (v1's)" not in text  # only the v2-stable variants
    assert "| the entry (trial 5, constant lr 9.7e-4) | - | not measured yet:" in text


def test_iqm_is_the_trimmed_mean_and_its_interval_holds_it():
    scipy_stats = pytest.importorskip("scipy.stats")
    for values in ([0.0, 0.29, 1.0, 1.0, 1.0], [0.76, 0.0, 1.0, 0.94], [0.5]):
        assert ppo_variants.iqm(values) == pytest.approx(scipy_stats.trim_mean(values, 0.25))
        lo, hi = ppo_variants.iqm_ci(values)
        assert min(values) <= lo <= ppo_variants.iqm(values) <= hi <= max(values)
    assert ppo_variants.iqm_ci([0.0, 1.0, 1.0]) == ppo_variants.iqm_ci([0.0, 1.0, 1.0])  # seeded


def test_an_unmeasured_slow_table_says_so_and_a_number_in_it_is_stale(tmp_path):
    """No results file: the block is the one line saying how to measure it, --check accepts
    it; a table pasted under that line is stale (no unsourced numbers in a block)."""
    root = _doc_root(tmp_path, "rl-experiments.md")
    name = "rl-v2-lin6"
    assert not (root / ppo_variants.results_file("v2-lin6")).exists()
    assert _run(root, name).returncode == 0
    doc = root / "docs" / "rl-experiments.md"
    text = doc.read_text()
    block = _block(text, name)
    assert block == pending_line(name, ppo_variants.TABLES["v2-lin6"][1]) + "\n"
    assert PENDING.match(block.strip())
    assert _run(root, name, "--check").returncode == 0
    doc.write_text(text.replace(block, block + "\n| 0 | 0.94 / 0.0301 | 0.65 / 0.040 |\n"))
    stale = _run(root, name, "--check")
    assert stale.returncode == 1 and name in stale.stderr
    # measured (a fixture results file): the block is the rendering, with its provenance
    _write(root, ppo_variants.results_file("v2-lin6"), _variants_results({"v2-lin6:0": 253.0}))
    assert _run(root, name).returncode == 0
    block = _block(doc.read_text(), name)
    assert PROVENANCE.match(block.split("\n", 1)[0])
    assert "| 0 | 253 | 23,456 | best (2.41M) | 0.94 |" in block
    assert _run(root, name, "--check").returncode == 0


@pytest.mark.parametrize("table", sorted(ppo_variants.TABLES))
def test_every_variant_of_a_table_is_registered(table):
    names, cost = ppo_variants.TABLES[table]
    assert names and all(n in ppo_variants.VARIANTS for n in names)
    assert PENDING.match(pending_line(f"rl-{table}", cost)), cost


def test_best_step_follows_the_training_rule():
    """best_model.zip is saved at a strict improvement of (success, -RMS, return): a later
    equal score does not move it, a fall (inf RMS) ranks below any finite RMS."""
    curve = [
        {"env_steps": 1, "success_rate": 0.0, "rms_error_median": float("inf"), "mean_return": 9},
        {"env_steps": 2, "success_rate": 0.0, "rms_error_median": 0.5, "mean_return": 1},
        {"env_steps": 3, "success_rate": 0.5, "rms_error_median": 0.04, "mean_return": 5},
        {"env_steps": 4, "success_rate": 0.5, "rms_error_median": 0.04, "mean_return": 5},
        {"env_steps": 5, "success_rate": 0.5, "rms_error_median": 0.03, "mean_return": 2},
        {"env_steps": 6, "success_rate": 0.25, "rms_error_median": 0.01, "mean_return": 9},
    ]
    assert ppo_variants.best_step(curve) == 5
    assert ppo_variants.best_step(curve[:4]) == 3
    assert ppo_variants.best_step([]) is None


def test_ppo_variants_needs_a_known_table_and_its_own_variants(capsys):
    with pytest.raises(SystemExit) as exc:
        ppo_variants.main(["--table", "v1-default", "--variants", "v2-lin6"])
    assert exc.value.code == 2
    assert "not variants of table v1-default" in capsys.readouterr().err


def test_ppo_variants_keeps_each_job_and_skips_the_measured_ones(tmp_path, monkeypatch):
    """The results file is the cache: a job in it is not trained again, a new one is added
    with its own provenance, non-finite scores are written as strings (valid JSON)."""
    ran = []

    def fake_job(name, seed, runs):
        ran.append((name, seed))
        return {"wall_s": 1.0, "best": {"nominal": {"rms_error_median": float("inf")}}}

    monkeypatch.setattr(ppo_variants, "run_job", fake_job)
    monkeypatch.setattr(ppo_variants, "expert_scores", lambda: {"nominal": {}})
    argv = ["--table", "v1-default", "--root", str(tmp_path), "--runs", str(tmp_path / "r")]
    assert ppo_variants.main([*argv, "--seeds", "0"]) == 0
    assert ppo_variants.main(argv) == 0
    assert ran == [("v1-default", 0), ("v1-default", 1), ("v1-default", 2)]
    data = json.loads((tmp_path / ppo_variants.results_file("v1-default")).read_text())
    assert sorted(data["jobs"]) == ["v1-default:0", "v1-default:1", "v1-default:2"]
    assert data["jobs"]["v1-default:0"]["best"]["nominal"]["rms_error_median"] == "inf"
    cmd = data["jobs"]["v1-default:1"]["provenance"]["command"]
    assert (
        cmd
        == "python -m benchmarks.ppo_variants --table v1-default --variants v1-default --seeds 1"
    )
    assert "expert" in data


def test_a_results_file_without_runs_is_still_pending(tmp_path):
    """ppo_variants writes the expert's scores before the first run: until a run is in the
    file the block stays the one line (no expert row without the runs it is compared to)."""
    root = _doc_root(tmp_path, "rl-experiments.md")
    _write(root, ppo_variants.results_file("v2-lin6"), {"jobs": {}, "expert": {}})
    assert _run(root, "rl-v2-lin6").returncode == 0
    block = _block((root / "docs" / "rl-experiments.md").read_text(), "rl-v2-lin6")
    assert PENDING.match(block.strip())


@pytest.mark.parametrize("name", sorted(ppo_variants.VARIANTS))
def test_every_variant_builds_its_model(name, tmp_path):
    """Each variant's overrides are what ``pendubot train --config`` accepts: the model is
    built from them as ``train`` builds it (a ``policy_kwargs`` Zoo string left unparsed
    once failed here, one hour into ``--table v2-prototypes``)."""
    from agents.rl.config import load_bc_config, load_hyperparams
    from agents.rl.train import build_model
    from agents.rl.vec_env import PendubotSB3VecEnv

    opts = ppo_variants.train_options(name, 0, tmp_path)
    config = dict(opts.config)
    load_bc_config(config.pop("bc", None))  # as train() takes it: bc.yml's overrides
    assert opts.bc == ppo_variants.VARIANTS[name].bc
    hp, sources = load_hyperparams(opts.algo, config, opts.env_id)
    assert all(sources[k] == "--config" for k in config)
    venv = PendubotSB3VecEnv(2, full_info=False)
    try:
        model = build_model(opts.algo, {**hp, "n_steps": 8, "batch_size": 16} if opts.algo ==
                             "ppo" else hp, venv, 0, None)  # fmt: skip
    finally:
        venv.close()
    pk = opts.config.get("policy_kwargs")
    if pk is not None:
        assert model.policy_kwargs["log_std_init"] == pk["log_std_init"]
        assert model.policy_kwargs["net_arch"] == pk["net_arch"]


def test_the_cheap_tables_run_on_numpys_avx2_code_on_every_x86_machine():
    """The child process that computes the cheap tables has numpy's AVX-512 loops off (they
    round sin/cos differently, which the chattering dt-0.02 row grows to the third digit)
    and OpenBLAS on its Haswell kernels; it disables only targets this numpy dispatches and
    this CPU has (numpy refuses any other), so the same holds on an AVX2-only machine."""
    baseline, found = rd.numpy_simd()
    env = rd.pinned_fp_env({"PATH": "/usr/bin"})
    assert env["PATH"] == "/usr/bin" and env[rd._FP_PINNED] == "1"
    if not {"AVX2", "X86_V3"} & set(baseline + found):
        assert set(env) == {"PATH", rd._FP_PINNED}
        return
    assert env["OPENBLAS_CORETYPE"] == "Haswell"
    off = env.get("NPY_DISABLE_CPU_FEATURES", "").split()
    assert set(off) <= set(found)
    code = ("import json, numpy as np; "
            "print(json.dumps(np.show_config(mode='dicts')['SIMD Extensions']))")  # fmt: skip
    child = subprocess.run([sys.executable, "-c", code], env=rd.pinned_fp_env(),
                           capture_output=True, text=True, check=True)  # fmt: skip
    simd = json.loads(child.stdout)
    assert not set(off) & set(simd["found"])
    assert not [f for f in simd["found"] if f.startswith("AVX512") or f == "X86_V4"]
    assert {"AVX2", "X86_V3"} & set(simd["baseline"] + simd["found"])


def test_the_provenance_names_the_cpus_vector_extension():
    line = "model name\t: Intel(R) Xeon(R) Gold\nflags\t\t: fpu sse2 avx avx2 fma{}\n"
    assert bp.cpu_description(line.format(" avx512f avx512dq")) == "Intel(R) Xeon(R) Gold, AVX-512"
    assert bp.cpu_description(line.format("")) == "Intel(R) Xeon(R) Gold, AVX2"
    assert bp.cpu_description("flags : sse2\n") == "unknown, no AVX2"
    prov = bp.provenance("python -m benchmarks.x")
    assert prov["cpu"] == bp.cpu_description() and "numpy" in prov["versions"]


def _tune_results(jobs: tuple[str, ...] = ("default", "tuned")) -> dict:
    """A fixture of benchmarks.tune_study's results: two trials, trial 1 the best."""
    params = {"learning_rate": 4.7e-4, "n_steps": 64, "minibatches": 2, "n_epochs": 10,
              "gae_lambda": 0.9, "clip_range": 0.2, "ent_coef": 5.9e-6, "log_std_init": -0.55,
              "width": 64, "gamma": 0.98}  # fmt: skip
    ev = {"env_steps": 402000, "success_rate": 0.25, "rms_error_median": 0.0336,
          "terminated_rate": 0.0, "mean_return": 330.4}  # fmt: skip
    trials = [
        {"number": 0, "state": "pruned", "value": None, "evals": 3, "params": params,
         "best_eval": {**ev, "rms_error_median": "inf", "success_rate": 0.0}, "wall_time": 61.2},
        {"number": 1, "state": "complete", "value": 0.24, "evals": 5, "params": params,
         "best_eval": ev, "wall_time": 120.0},
    ]  # fmt: skip
    out = _variants_results({k: 200.0 for k in jobs})
    for j in out["jobs"].values():
        j.update(train_wall_s=150.4, env_steps=3014656)
    study = {"trials": trials, "best_trial": 1, "provenance": PROV, "config": {"n_epochs": 10}}
    return {"study": study, "jobs": out["jobs"], "provenance": PROV}


def test_tune_tables_render_the_trials_and_both_trainings():
    res = _tune_results()
    text = rl_tables.tune_trials(res)
    assert ("| 0 | pruned | 3 | 0.00, inf, 330, 0.40M | 4.7e-4 | 64 | 2 | 10 | 0.9 | 0.2 | "
            "5.9e-6 | -0.55 | 64 | 0.98 | 61 |") in text  # fmt: skip
    assert "| **1** | complete | 5 | 0.25, 0.0336, 330, 0.40M |" in text
    text = rl_tables.tuned_vs_default(res)
    assert ("| default (`ppo.yml` at the study's commit) | 3.01M | 150 | 23,456 | best (2.41M) | "
            "0.94 | 0.0195 | "
            "0.34 | inf | 0.34 | inf |") in text  # fmt: skip
    assert "| the study's best (trial 1) | 3.01M |" in text
    assert "| | | | | final | 0.94 |" in text
    missing = rl_tables.tuned_vs_default(_tune_results(("default",)))
    assert "| the study's best (trial 1) | not measured yet: `python -m benchmarks.tune_study`" \
        in missing  # fmt: skip
    line = provenance_line(rl_tables._tune_provenance(res))
    assert PROVENANCE.match(line), line
    assert "the study and 2 training run(s) measured 2026-12-18 at commit abc1234" in line


def test_tune_tables_are_pending_until_measured_then_rendered(tmp_path):
    root = _doc_root(tmp_path, "rl.md")
    for name in ("rl-tune-trials", "rl-tuned-vs-default"):
        assert _run(root, name).returncode == 0
        block = _block((root / "docs" / "rl.md").read_text(), name)
        assert block == pending_line(name, rl_tables.TUNE_COST) + "\n"
    _write(root, rl_tables.TUNE_RESULTS, _tune_results())
    assert _run(root, "rl-tuned-vs-default").returncode == 0
    block = _block((root / "docs" / "rl.md").read_text(), "rl-tuned-vs-default")
    assert PROVENANCE.match(block.split("\n", 1)[0])
    assert "| the study's best (trial 1) | 3.01M | 150 |" in block
    assert _run(root, "rl-tuned-vs-default", "--check").returncode == 0


def test_tune_study_refuses_no_trials(capsys):
    with pytest.raises(SystemExit) as exc:
        tune_study.main(["--trials", "0"])
    assert exc.value.code == 2
    assert "--trials must be >= 1" in capsys.readouterr().err


def test_bc_finetune_table_reads_the_held_out_curve_and_both_checkpoints():
    res = _variants_results({"bc-coef-100:0": 60.0})
    res["jobs"]["bc-coef-100:0"]["heldout_rms"] = [[0, 4.9e-3], [150_000, 4.2e-3],
                                                   [311_296, "inf"]]  # fmt: skip
    text = rl_tables.bc_finetune_table(res)
    row = "| **+ auxiliary cloning loss, weight 100** (`bc.yml`) | 4.9e-3 / 4.2e-3 / falls |"
    assert row + " 0.94 / 0.0195, 0.34, 0.34 | 0.94 / 0.0195, 0.34, 0.34 |" in text
    assert "| lr 3e-5, `log_std` -4 | not measured yet:" in text


def test_seed_tables_of_the_comparison_skip_a_missing_final_model():
    nominal = {"episodes": 17, "success_rate": 16 / 17, "rms_error_median": 1.98e-4}
    cat = {"episodes": 40, "success_rate": 0.975, "rms_error_median": 0.0157}
    suite = {"nominal": nominal, "reference": cat, "plant": cat}
    job = {"seed": 0, "train_wall_time": 91.6, "env_steps": 1015808, "suite": suite}
    res = {"methods": {"residual": {"jobs": [job]}}, "expert": {"suite": suite}}
    text = rl_tables.rl_seeds("residual")(res)
    assert "| 0 | 92 | 1015808 | best | 0.94 (16/17) | 1.98e-4 | 0.97 | 0.97 | 0.0157 |" in text
    assert "final" not in text


def _sweep_job(root: Path, seed: int, nominal: float) -> None:
    """One complete PPO job of the committed grid ``standard`` (scored on a suite that is
    not the package's, so that no expert row is computed)."""
    cats = {c: {"success_rate": nominal, "rms_error_median": 0.02}
            for c in ("nominal", "reference", "plant")}  # fmt: skip
    rec = {"env_steps": 1000, "wall_time": 5.0, "success_rate": nominal, "mean_return": 10.0,
           "rms_error_median": 0.02}  # fmt: skip
    _write(root, f"benchmarks/results/sweep/standard/ppo/s{seed}/result.json",
           {"status": "complete", "algo": "ppo", "seed": seed, "curve": [rec], "final": rec,
            "best": rec, "env_steps": 1000, "wall_time": 6.0,
            "suite": {"suite": "test-only", "final": cats, "best": cats}})  # fmt: skip


def test_the_cost_table_sums_the_complete_jobs_wall_time_into_core_hours(tmp_path):
    """sweep-cost: per grid and algorithm, the complete jobs of sweep.json's (an incomplete
    or failed result and a job with no result do not count), the median and range of their
    wall times in minutes, and their sum in core-hours; the total row adds the grids."""
    root = tmp_path
    _write(root, "benchmarks/results/sweep/standard/sweep.json",
           {"jobs": {"ppo": [0, 1, 2, 3], "sac": [0]}})  # fmt: skip
    _write(root, "benchmarks/results/sweep/other/sweep.json", {"jobs": {"ppo": [0]}})
    for seed, wall in ((0, 600.0), (1, 1800.0), (2, 3600.0)):
        _write(root, f"benchmarks/results/sweep/standard/ppo/s{seed}/result.json",
               {"status": "complete", "wall_time": wall, "env_steps": 4096})  # fmt: skip
    _write(root, "benchmarks/results/sweep/standard/sac/s0/result.json",
           {"status": "failed", "wall_time": 99.0, "env_steps": 10})  # fmt: skip
    _write(root, "benchmarks/results/sweep/other/ppo/s0/result.json",
           {"status": "complete", "wall_time": 7200.0, "env_steps": 8192})  # fmt: skip
    text = sweep_tables.cost_block(root)
    # (600 + 1800 + 3600) s = 1.67 h; median 30 min, range 10-60 min; "standard" comes first
    assert "| standard | ppo | 3 of 4 | 4,096 | 30 (10-60) | 1.67 |" in text
    assert "| standard | sac | 0 of 1 | - | - | 0.00 |" in text
    assert "| other | ppo | 1 of 1 | 8,192 | 120 (120-120) | 2.00 |" in text
    assert text.index("| standard | ppo") < text.index("| other | ppo")
    assert "| all | | 4 of 6 | | | 3.7 |" in text
    # an even count's median is the mean of the middle two
    _write(root, "benchmarks/results/sweep/standard/ppo/s3/result.json",
           {"status": "complete", "wall_time": 4200.0, "env_steps": 4096})  # fmt: skip
    assert "| standard | ppo | 4 of 4 | 4,096 | 45 (10-70) |" in sweep_tables.cost_block(root)
    assert "No sweep results" in sweep_tables.cost_block(tmp_path / "empty")


def _curve_job(root: Path, rel: str, returns: dict[int, float], status: str = "complete") -> None:
    """A job whose learning curve has a held-out ``mean_return`` at each env-step given."""
    curve = [{"env_steps": s, "wall_time": s / 100, "success_rate": 0.0, "mean_return": r,
              "rms_error_median": 0.1} for s, r in returns.items()]  # fmt: skip
    _write(root, f"benchmarks/results/sweep/{rel}/result.json",
           {"status": status, "env_steps": max(returns), "wall_time": max(returns) / 100,
            "curve": curve})  # fmt: skip


def test_the_sb3_against_sbx_table_reads_the_sbx_runs_at_the_sb3_runs_budget(tmp_path):
    """rl-sb3-vs-sbx: per algorithm of the sb3-vs-sbx grid, its complete SB3 runs at 1e5
    env-steps against the standard grid's sbx_ALGO runs read at 1e5 of their longer curves
    (not at their end); a failed job does not count; an algorithm without SBX runs shows
    missing."""
    root = tmp_path
    assert "No SB3 runs" in sweep_tables.sb3_vs_sbx_block(root)
    _write(root, "benchmarks/results/sweep/sb3-vs-sbx/sweep.json",
           {"jobs": {"td3": [0, 1, 2], "sac": [0]}})  # fmt: skip
    _curve_job(root, "sb3-vs-sbx/td3/s0", {50_000: 1.0, 100_000: 10.0})
    _curve_job(root, "sb3-vs-sbx/td3/s1", {50_000: 1.0, 100_000: 20.0})
    _curve_job(root, "sb3-vs-sbx/td3/s2", {100_000: 999.0}, status="failed")
    for seed, at_1e5 in ((0, 30.0), (1, 40.0)):
        _curve_job(root, f"standard/sbx_td3/s{seed}",
                   {50_000: 1.0, 100_000: at_1e5, 1_000_000: 5000.0})  # fmt: skip
    rows = {(r["algo"], r["backend"]): r for r in sweep_tables.sb3_vs_sbx_rows(root, reps=200)}
    sb3, sbx = rows["td3", "SB3 (torch)"], rows["td3", "SBX (JAX)"]
    assert sb3["runs"] == 2 and sbx["runs"] == 2
    # the IQM of two runs is their mean
    assert sb3["cells"]["mean_return"]["iqm"] == pytest.approx(15.0)
    assert sbx["cells"]["mean_return"]["iqm"] == pytest.approx(35.0)  # at 1e5, not 5000
    assert rows["sac", "SBX (JAX)"]["runs"] == 0
    block = sweep_tables.sb3_vs_sbx_block(root)
    assert "| td3 | SBX (JAX) | 2 | 0.00 [0.00, 0.00] | 35 [30, 40] |" in block
    assert "| sac | SB3 (torch) | 0 | missing | missing |" in block


@pytest.mark.slow  # three reports of 50,000 resamples with a figure
def test_the_sweep_section_follows_the_committed_results_and_check_fails_when_stale(
    tmp_path, capsys
):
    """rl-sweep: without results it says so; with a grid it names the jobs not run yet;
    a new result makes both the committed report and the table stale for --check; the
    rewrite brings them back; a wrong number in the block is stale too. (In this process:
    the block needs no child process, unlike the cheap tables.)"""

    def run(*args: str):
        code = rd.main([*args, "--only", "rl-sweep", "--root", str(root)])
        return subprocess.CompletedProcess(args, code, *capsys.readouterr())

    root = _doc_root(tmp_path, "rl.md")
    doc = root / "docs" / "rl.md"
    # the committed page holds the committed results' block; this root has no results
    assert run().returncode == 0 and run("--check").returncode == 0
    assert "No sweep results are committed yet" in _block(doc.read_text(), "rl-sweep")
    _write(root, "benchmarks/results/sweep/standard/sweep.json",
           {"algos": ["ppo"], "seeds": [0, 1, 2, 3, 4], "jobs": {"ppo": [0, 1, 2, 3, 4]},
            "budget": {"kind": "standard", "value": None}})  # fmt: skip
    assert run("--check").returncode == 1  # the block says "no results"
    assert run().returncode == 0
    block = _block(doc.read_text(), "rl-sweep")
    assert "No sweep job has a complete result yet" in block and "0 of 5 jobs" in block
    assert "ppo: s0, s1, s2, s3, s4 not run yet" in block and "|" not in block  # no numbers
    for seed, nominal in ((0, 1.0), (1, 0.5)):
        _sweep_job(root, seed, nominal)
    stale = run("--check")
    assert stale.returncode == 1 and "report.json is missing" in stale.stderr
    assert run().returncode == 0
    report = root / "benchmarks/results/sweep/report"
    assert (report / "curves.png").read_bytes().startswith(b"\x89PNG")
    block = _block(doc.read_text(), "rl-sweep")
    # two runs: the IQM is their mean, (1.0 + 0.5) / 2
    assert "| ppo | final | 2 of 5 | 0.75 [0.50, 1.00] |" in block
    assert "ppo: s2, s3, s4 not run yet" in block
    assert "](../benchmarks/results/sweep/report/curves.png)" in block
    assert run("--check").returncode == 0
    _sweep_job(root, 2, 0.0)  # a job finished and committed, the docs not regenerated
    stale = run("--check")
    assert stale.returncode == 1 and "is not the report of the results" in stale.stderr
    assert run().returncode == 0
    assert "| ppo | final | 3 of 5 | 0.50 [" in _block(doc.read_text(), "rl-sweep")
    assert run("--check").returncode == 0
    text = doc.read_text()
    doc.write_text(text.replace("| 3 of 5 | 0.50 [", "| 3 of 5 | 0.60 ["))
    stale = run("--check")
    assert stale.returncode == 1 and "stale tables: rl-sweep" in stale.stderr
