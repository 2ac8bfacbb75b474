"""``python -m benchmarks.ship_agents``: one agent per algorithm from a sweep, the final model of
the median seed, into a copy of ``agents/shipped/``.

The sweep is a fixture built here: a ``sweep.json`` and, per job, a crafted ``result.json``
(scores chosen by hand so that every wrong rule picks another seed) beside real model files
(untrained PPO nets of 8x8 saved by ``save_agent``: loading and acting is what is checked, not
learning). PPO's ``model.zip`` of seed ``s`` carries observation statistics of mean ``s / 100``
(its ``best_model.zip`` ``-s / 100``), so a shipped file tells which file it was. The SBX TD3
jobs' model files are placeholders, except in the slow tests that ship and load them (real
untrained SBX nets: jax's first compilation takes 5-20 s)."""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.running_mean_std import RunningMeanStd

from agents.cli import main as pendubot
from agents.cli.common import default_policies
from agents.outputs import TMP_PREFIX
from agents.policies import registry, sb3_models
from agents.policies.sb3_models import load_agent, save_agent
from benchmarks import ship_agents as sa
from pendubot_env import ENV_ID_V2

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "shipped"
#: the expert's held-out level that benchmarks/rl_comparison.py recorded in curves.json
LEVEL = json.loads((SHIPPED / "curves.json").read_text())["expert"]["heldout_rms_error_median"]
PPO_HP = {"n_timesteps": 1000, "n_envs": 2, "normalize": {"norm_obs": True, "norm_reward": True}}
TD3_HP = {"n_timesteps": 1000, "n_envs": 1, "normalize": False}
#: 'all' success of each PPO seed's final model and of its best checkpoint, by hand: the
#: final models rank s0 s2 s4 s1 s3 (median s4, best s0); the best checkpoints rank
#: s1 s3 s2 s0 s4 (their median s2, best s1); the nominal category ranks s4 last
FINAL = {0: 0.9, 1: 0.5, 2: 0.7, 3: 0.3, 4: 0.6}
BEST = {0: 0.2, 1: 0.95, 2: 0.4, 3: 0.8, 4: 0.1}
NOMINAL = {0: 1.0, 1: 1.0, 2: 1.0, 3: 1.0, 4: 0.0}
OBS = np.array([[np.pi / 2, 0.1, 0.0, 0.0, 0.0, 1.0]], np.float32)


def _suite(all_success: float, nominal: float, rms: float | None) -> dict:
    def cat(success: float) -> dict:
        return {"episodes": 4, "success_rate": success, "rms_error_median": rms}

    return {"nominal": cat(nominal), "reference": cat(0.25), "plant": cat(0.5),
            "all": cat(all_success)}  # fmt: skip


def _result(algo: str, seed: int, final: float, best: float, nominal: float, hp: dict) -> dict:
    curve = [
        {"env_steps": 0, "wall_time": 0.5, "rms_error_median": None, "success_rate": 0.0,
         "mean_return": 1.0, "timesteps": 0},
        {"env_steps": 1024, "wall_time": 9.5, "rms_error_median": 0.01 * (seed + 1),
         "success_rate": final, "mean_return": 100.0 + seed, "timesteps": 1024},
    ]  # fmt: skip
    return {
        "status": "complete", "algo": algo, "seed": seed, "grid": f"digest-{algo}",
        "budget": {"timesteps": 1000, "minutes": None},
        "suite": {"suite": "1", "final": _suite(final, nominal, 0.02 + 0.001 * seed),
                  "best": _suite(best, nominal, 0.01)},
        "curve": curve, "rl_env_steps": 1024, "expert_env_steps": 0, "env_steps": 1024,
        "wall_time": 10.0 + seed, "job_wall_time": 11.0 + seed, "hyperparameters": hp,
        "versions": {"pendubot": "0.2.0", "stable_baselines3": "2.9.2"},
        "model": "model.zip", "best_model": "best_model.zip",
    }  # fmt: skip


def _ppo(path: Path, seed: int, mean: float) -> None:
    net = {"net_arch": [8, 8], "activation_fn": th.nn.Tanh}
    model = PPO("MlpPolicy", gym.make(ENV_ID_V2), seed=seed, device="cpu", n_steps=16,
                batch_size=16, policy_kwargs=net)  # fmt: skip
    rms = RunningMeanStd(shape=(6,))
    rms.mean, rms.var = np.full(6, mean), np.ones(6)
    save_agent(model, path, algo="ppo", env_kwargs={"episode_duration": 10.0}, env_id=ENV_ID_V2,
               obs_rms=rms, extra={"seed": seed})  # fmt: skip


def _td3(path: Path, seed: int) -> None:
    import sbx

    from agents.rl.vec_env import PendubotSB3VecEnv

    env = PendubotSB3VecEnv(1, episode_duration=0.5)
    model = sbx.TD3("MlpPolicy", env, seed=seed, buffer_size=100, learning_starts=10,
                    policy_kwargs={"net_arch": [8, 8]})  # fmt: skip
    save_agent(model, path, algo="sbx_td3", env_kwargs={"episode_duration": 10.0},
               env_id=ENV_ID_V2, extra={"seed": seed})  # fmt: skip


def _write(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))


@pytest.fixture(scope="module")
def sweep_fixture(tmp_path_factory) -> Path:
    """PPO with 5 complete seeds; SBX TD3 with seeds 0 and 1 complete (s1 the better) and
    seed 2 failed."""
    d = tmp_path_factory.mktemp("sweep")
    grid = {"env_id": ENV_ID_V2, "budget": {"kind": "timesteps", "value": 1000},
            "eval": {"episodes": 8, "freq": None, "duration": 30.0, "suite": "default"},
            "versions": {}, "algos": ["ppo", "sbx_td3"], "seeds": [0, 1, 2, 3, 4],
            "jobs": {"ppo": [0, 1, 2, 3, 4], "sbx_td3": [0, 1, 2]},
            "hyperparameters": {"ppo": PPO_HP, "sbx_td3": TD3_HP}}  # fmt: skip
    _write(d / "sweep.json", grid)
    for s in FINAL:
        run = d / "ppo" / f"s{s}"
        _write(run / "result.json", _result("ppo", s, FINAL[s], BEST[s], NOMINAL[s], PPO_HP))
        _ppo(run / "model.zip", s, s / 100)
        _ppo(run / "best_model.zip", s, -s / 100)
        (run / "vecnormalize.pkl").write_bytes(b"for resuming only")
    for s, score in ((0, 0.1), (1, 0.4)):
        run = d / "sbx_td3" / f"s{s}"
        _write(run / "result.json", _result("sbx_td3", s, score, 0.9, 0.0, TD3_HP))
        for name in ("model.zip", "best_model.zip"):
            (run / name).write_bytes(b"placeholder (sbx_fixture writes a real SBX model)")
    failed = {"status": "failed", "algo": "sbx_td3", "seed": 2, "error": "RuntimeError: boom"}
    _write(d / "sbx_td3" / "s2" / "result.json", failed)
    return d


@pytest.fixture(scope="module")
def sbx_fixture(sweep_fixture, tmp_path_factory) -> Path:
    """The fixture sweep with real SBX TD3 models."""
    d = Path(shutil.copytree(sweep_fixture, tmp_path_factory.mktemp("sbx") / "sweep"))
    for s in (0, 1):
        _td3(d / "sbx_td3" / f"s{s}" / "model.zip", s)
        shutil.copyfile(
            d / "sbx_td3" / f"s{s}" / "model.zip", d / "sbx_td3" / f"s{s}" / "best_model.zip"
        )
    return d


@pytest.fixture
def sweep(sweep_fixture, tmp_path) -> Path:
    """A private copy of the fixture sweep (a test may damage it)."""
    return Path(shutil.copytree(sweep_fixture, tmp_path / "sweep"))


@pytest.fixture
def dest(tmp_path) -> Path:
    """A copy of the package's agents/shipped/."""
    return Path(shutil.copytree(SHIPPED, tmp_path / "shipped"))


def _digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir())}


def _mean(path: Path) -> float:
    with zipfile.ZipFile(path) as z:
        return float(json.loads(z.read("pendubot.json"))["obs_normalization"]["mean"][0])


def _run(*argv: str, dest: Path) -> int:
    return sa.main([*argv, "--dest", str(dest)])


@pytest.fixture
def level(monkeypatch) -> None:
    """The expert's held-out level as recorded (measured in the slow test below)."""
    monkeypatch.setattr(sa, "heldout_expert_level", lambda grid: LEVEL)


# ------------------------------------------------------------------------------ the choice
def test_the_median_seeds_final_model_is_shipped_not_its_best_checkpoint_nor_the_best_seed(
    sweep, dest, level, capsys
):
    assert _run("--sweep", str(sweep), "--algos", "ppo", dest=dest) == 0
    entry = json.loads((dest / "manifest.json").read_text())["agents"]["ppo"]
    # by hand: 0.9 (s0) > 0.7 (s2) > 0.6 (s4) > 0.5 (s1) > 0.3 (s3); the 3rd of 5 is s4
    assert entry["seed"] == 4 and entry["checkpoint"] == "model.zip"
    assert [r["seed"] for r in entry["sweep"]["ranking"]] == [0, 2, 4, 1, 3]
    shipped = (dest / "ppo.zip").read_bytes()
    assert shipped == (sweep / "ppo" / "s4" / "model.zip").read_bytes()
    assert _mean(dest / "ppo.zip") == pytest.approx(0.04, abs=1e-12)  # s4's final statistics
    for wrong in ("s4/best_model.zip", "s0/model.zip", "s2/model.zip", "s1/best_model.zip"):
        assert shipped != (sweep / "ppo" / wrong).read_bytes(), wrong
    out = capsys.readouterr().out
    assert "| 3 | 4 | 0.600 |" in out and "**shipped**" in out.split("| 3 | 4 |")[1].split("\n")[0]


def test_the_ranking_breaks_ties_by_rms_then_seed_and_takes_the_better_middle_of_an_even_count():
    def score(seed: int, success: float, rms: float) -> sa.SeedScore:
        return sa.SeedScore(seed, success, rms, {})

    scores = [score(0, 0.5, 0.03), score(1, 0.5, float("inf")), score(2, 0.5, 0.01),
              score(3, 0.8, 0.09), score(4, 0.5, 0.01)]  # fmt: skip
    ranked = sorted(scores, key=sa.rank_key)
    # success first (s3); then RMS, lower first (s2 and s4 tie: the lower seed); none last
    assert [s.seed for s in ranked] == [3, 2, 4, 0, 1]
    for n, rank in ((1, 1), (2, 1), (3, 2), (4, 2), (5, 3), (6, 3)):
        assert sa.Selection("x", tuple(range(n)), (), tuple(ranked[:1] * n)).rank == rank, n


# ------------------------------------------------------------------------------ refusals
def test_an_incomplete_grid_is_refused_in_one_line_and_nothing_is_written(sweep, dest, capsys):
    before = _digest(dest)
    for argv in ([], ["--algos", "sbx_td3"], ["--algos", "ppo,sbx_td3"]):
        assert _run("--sweep", str(sweep), *argv, dest=dest) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "sbx_td3: 1 of 3 seeds not complete" in err[0], err
        assert "s2: failed (RuntimeError: boom)" in err[0]
    assert _digest(dest) == before


def test_only_the_shipped_seeds_model_file_is_needed(sweep, dest, level, capsys):
    """The ranking reads result.json alone: a grid whose other seeds kept only their results
    (the committed files) ships the median seed; without the median seed's model.zip the
    command is one line and exit 2, and nothing is written."""
    for seed in (0, 1, 2, 3):  # the median of the fixture's PPO seeds is s4
        (sweep / "ppo" / f"s{seed}" / "model.zip").unlink()
    assert _run("--sweep", str(sweep), "--algos", "ppo", dest=dest) == 0
    entry = json.loads((dest / "manifest.json").read_text())["agents"]["ppo"]
    assert entry["seed"] == 4 and entry["sweep"]["not_complete"] == []
    (sweep / "ppo" / "s4" / "model.zip").unlink()
    before = _digest(dest)
    assert _run("--sweep", str(sweep), "--algos", "ppo", dest=dest) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the median seed s4 (rank 3 of 5) has no model.zip" in err[0], err
    assert _digest(dest) == before


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--sweep", "{tmp}/nowhere"], "no such directory"),
        (["--sweep", "{tmp}"], "no sweep.json"),
        (["--sweep", "{sweep}", "--algos", "sac"], "--algos sac: not in the grid"),
        (["--sweep", "{sweep}", "--algos", "ppo,ppo"], "duplicate ppo"),
        (["--sweep", "{sweep}", "--allow-incomplete", "sbx_td3"], "named in --algos"),
        (["--sweep", "{sweep}", "--algos", "ppo", "--allow-incomplete", "sbx_td3"], "in --algos"),
        (["--sweep", "{sweep}", "--algos", "ppo", "--dest", "{tmp}/nowhere"], "--dest"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(sweep, dest, tmp_path, capsys, argv, message):
    before = _digest(dest)
    argv = [a.format(tmp=tmp_path, sweep=sweep) for a in argv]
    assert sa.main(argv if "--dest" in argv else [*argv, "--dest", str(dest)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert _digest(dest) == before


def test_a_result_without_suite_scores_is_refused(sweep, dest, capsys):
    path = sweep / "ppo" / "s3" / "result.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "suite": {}}))
    assert _run("--sweep", str(sweep), "--algos", "ppo", "--dry-run", dest=dest) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ppo s3: result.json has no benchmark-suite score" in err[0], err


# ------------------------------------------------------------------------------ the manifest
def test_the_manifest_records_the_choice_and_keeps_the_other_entries(sweep, dest, level):
    old = json.loads((dest / "manifest.json").read_text())
    old_curves = json.loads((dest / "curves.json").read_text())
    assert _run("--sweep", str(sweep), "--algos", "ppo", dest=dest) == 0
    new = json.loads((dest / "manifest.json").read_text())
    assert list(new["agents"]) == list(old["agents"])  # ppo replaced in its place
    for name in old["agents"]:
        if name != "ppo":  # the comparison's entries, their files and curves: unchanged
            assert new["agents"][name] == old["agents"][name], name
            f = old["agents"][name]["file"]
            assert (dest / f).read_bytes() == (SHIPPED / f).read_bytes(), name
    assert new["command"] == old["command"] and new["note"] == sa.MANIFEST_NOTE
    e = new["agents"]["ppo"]
    assert (e["file"], e["algo"], e["env_id"]) == ("ppo.zip", "ppo", ENV_ID_V2)
    assert (e["env_steps"], e["rl_env_steps"], e["train_wall_time_s"]) == (1024, 1024, 14.0)
    assert e["hyperparams"] == PPO_HP and e["versions"]["stable_baselines3"] == "2.9.2"
    assert e["metrics"]["all"]["success_rate"] == 0.6 and e["suite_version"] == "1"
    rec = e["sweep"]
    assert rec["dir"] == str(sweep.resolve()) and rec["run"] == "ppo/s4" and rec["rank"] == 3
    assert rec["criterion"] == sa.CRITERION and rec["not_complete"] == []
    assert rec["ranking"][0] == {"seed": 0, "success_rate": 0.9, "rms_error_median": 0.02}
    assert rec["command"] == f"python -m benchmarks.ship_agents --sweep {sweep.resolve()} " \
        f"--algos ppo --dest {dest.resolve()}"  # fmt: skip
    curves = json.loads((dest / "curves.json").read_text())
    assert curves["expert"] == old_curves["expert"]
    assert curves["agents"]["ppo"]["seed"] == 4 and curves["agents"]["ppo"]["curve"][-1] == {
        "env_steps": 1024, "wall_time": 9.5, "rms_error_median": 0.05, "success_rate": 0.6,
        "mean_return": 104.0}  # fmt: skip
    for name in old["agents"]:
        if name != "ppo":
            assert curves["agents"][name] == old_curves["agents"][name], name


def test_the_dry_run_prints_the_plan_and_writes_nothing(sweep, dest, capsys):
    # the entry it would replace is set here, not taken from the repository's manifest (which
    # changes when agents are shipped): one of benchmarks.rl_comparison, seed 2's best checkpoint
    path = dest / "manifest.json"
    manifest = json.loads(path.read_text())
    entry = {k: v for k, v in manifest["agents"]["ppo"].items() if k != "sweep"}
    manifest["agents"]["ppo"] = {**entry, "seed": 2, "checkpoint": "best_model.zip"}
    path.write_text(json.dumps(manifest))
    before = _digest(dest)
    assert _run("--sweep", str(sweep), "--algos", "ppo", "--dry-run", dest=dest) == 0
    out = capsys.readouterr().out
    assert "would ship ppo: seed 4 (rank 3 of 5), model.zip ->" in out
    assert "replaces the entry of benchmarks.rl_comparison (seed 2, best_model.zip)" in out
    assert _digest(dest) == before


def test_a_different_expert_level_is_refused(sweep, dest, monkeypatch, capsys):
    """curves.json draws every curve against one expert level: a sweep whose held-out starts
    give another one cannot join the kept curves."""
    monkeypatch.setattr(sa, "heldout_expert_level", lambda grid: 2 * LEVEL)
    before = _digest(dest)
    assert _run("--sweep", str(sweep), "--algos", "ppo", dest=dest) == 2
    assert "their held-out starts differ" in capsys.readouterr().err
    assert _digest(dest) == before


def test_the_sweeps_held_out_starts_give_the_expert_level_recorded_by_the_comparison():
    """The fixture grid's evaluation (8 starts of 30 s, pendubot sweep's default) is that of
    benchmarks/rl_comparison.py's v2 runs: the expert, deterministic, scores as recorded
    (relative 1e-9: the same code path, only float summation order could differ)."""
    grid = {"env_id": ENV_ID_V2, "eval": {"episodes": 8, "duration": 30.0}}
    assert sa.heldout_expert_level(grid) == pytest.approx(LEVEL, rel=1e-9)


# ------------------------------------------------------------------------------ atomicity
def test_a_model_that_does_not_load_aborts_before_any_write(sweep, dest, level, capsys):
    path = sweep / "ppo" / "s4" / "model.zip"
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])  # truncated
    before = _digest(dest)
    assert _run("--sweep", str(sweep), "--algos", "ppo", dest=dest) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ppo s4 model.zip:" in err[0], err
    assert _digest(dest) == before  # no file replaced, no temporary file left


def test_an_interrupt_while_writing_leaves_the_shipped_agents_as_they_were(
    sweep, dest, level, monkeypatch
):
    copy = shutil.copyfile
    calls: list[object] = []

    def copy_then_interrupt(src, dst):
        calls.append(src)
        if len(calls) == 2:  # ppo's copy is written and checked; the second is interrupted
            raise KeyboardInterrupt
        return copy(src, dst)

    monkeypatch.setattr(sa.shutil, "copyfile", copy_then_interrupt)
    before = _digest(dest)
    with pytest.raises(KeyboardInterrupt):
        sa.main(["--sweep", str(sweep), "--algos", "ppo,sbx_td3", "--allow-incomplete",
                 "sbx_td3", "--dest", str(dest)])  # fmt: skip
    assert len(calls) == 2
    assert _digest(dest) == before
    assert not [p for p in dest.iterdir() if p.name.startswith(TMP_PREFIX)]


# ------------------------------------------------------------------------------ SBX, registry
def test_an_sbx_algorithm_retires_the_comparisons_entry_of_its_sb3_twin_only():
    manifest = {"agents": {"td3": {"file": "td3.zip"}, "sac": {"file": "sac.zip", "sweep": {}},
                           "tqc": {"file": "tqc.zip"}, "ppo": {"file": "ppo.zip"}}}  # fmt: skip
    # sac was shipped from a sweep (kept); tqc's twin is not shipped; ppo has no SBX twin
    assert sa.retired_entries(manifest, ["ppo", "sbx_td3", "sbx_sac"]) == ["td3"]


@pytest.fixture
def shipped_here(monkeypatch, sbx_fixture, tmp_path, dest, level) -> Path:
    """``dest`` with the fixture's PPO and SBX TD3 shipped, as the package's shipped agents;
    before, ``dest`` also held comparison entries (no sweep record) of the SB3 TD3 and SAC,
    as the package's did before their SBX twins were shipped (copies of its PPO file: they
    are never loaded)."""
    sweep = Path(shutil.copytree(sbx_fixture, tmp_path / "sweep"))
    manifest = json.loads((dest / "manifest.json").read_text())
    for twin in ("td3", "sac"):
        shutil.copyfile(dest / "ppo.zip", dest / f"{twin}.zip")
        entry = {k: v for k, v in manifest["agents"]["bc"].items() if k != "sweep"}
        manifest["agents"][twin] = {**entry, "file": f"{twin}.zip", "algo": twin}
    (dest / "manifest.json").write_text(json.dumps(manifest))
    argv = ["--sweep", str(sweep), "--algos", "ppo,sbx_td3", "--allow-incomplete", "sbx_td3"]
    assert _run(*argv, dest=dest) == 0
    monkeypatch.setattr(sb3_models, "SHIPPED_DIR", dest)
    monkeypatch.setattr(sb3_models, "SHIPPED_MANIFEST", dest / "manifest.json")
    return dest


@pytest.mark.slow  # jax's first compilation of the SBX nets: 5-20 s
def test_an_sbx_agent_replaces_its_sb3_twin_and_the_shipped_files_load_and_act(shipped_here):
    manifest = json.loads((shipped_here / "manifest.json").read_text())["agents"]
    assert "td3" not in manifest and not (shipped_here / "td3.zip").exists()  # retired
    assert "sac" in manifest and (shipped_here / "sac.zip").is_file()  # its twin not shipped
    assert manifest["sac"]["algo"] == "sac"
    e = manifest["sbx_td3"]
    # of the 2 complete seeds (0.1 and 0.4), the better middle one: s1
    assert e["seed"] == 1 and e["file"] == "sbx_td3.zip"
    assert e["sweep"]["not_complete"] == ["s2: failed (RuntimeError: boom)"]
    for name in ("ppo", "sbx_td3", "bc"):
        policy = registry.make_policy(f"shipped:{name}")
        action = np.asarray(policy.predict(OBS, deterministic=True)[0])
        assert action.shape == (1, 1) and np.all(np.abs(action) <= 1.0), name
    ppo = load_agent("auto", shipped_here / "ppo.zip")
    # the shipped PPO normalises with seed 4's final statistics (mean 0.04, variance 1);
    # relative 1e-6: its output is float32
    np.testing.assert_allclose(ppo.normalize_obs(OBS), (OBS - 0.04) / np.sqrt(1 + 1e-8), rtol=1e-6)


def _sbx_file(path: Path, like: Path) -> None:
    """An SBX model file that is never loaded: the metadata of ``like`` (a PPO file of the same
    env) as an ``sbx_td3`` one, and an empty state."""
    with zipfile.ZipFile(like) as z:
        meta = json.loads(z.read("pendubot.json"))
    meta.update(algo="sbx_td3", backend="sbx", policy_kwargs={"net_arch": [8, 8]})
    meta["obs_normalization"] = None
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("pendubot.json", json.dumps(meta))
        z.writestr("sbx_state.msgpack", b"\x80")


def test_without_the_sbx_extra_compare_skips_the_sbx_agents_with_a_note(
    sweep, dest, level, monkeypatch, capsys, tmp_path
):
    assert _run("--sweep", str(sweep), "--algos", "ppo", dest=dest) == 0
    manifest = json.loads((dest / "manifest.json").read_text())
    # one SBX agent, whichever the repository ships
    agents = {k: v for k, v in manifest["agents"].items() if not k.startswith("sbx_")}
    manifest["agents"] = {**agents, "sbx_td3": {"file": "sbx_td3.zip", "algo": "sbx_td3"}}
    (dest / "manifest.json").write_text(json.dumps(manifest))
    _sbx_file(dest / "sbx_td3.zip", dest / "ppo.zip")
    monkeypatch.setattr(sb3_models, "SHIPPED_DIR", dest)
    monkeypatch.setattr(sb3_models, "SHIPPED_MANIFEST", dest / "manifest.json")
    monkeypatch.setitem(sys.modules, "sbx", None)  # import sbx now raises ImportError
    classes = sb3_models.ALGOS._cache  # the classes imported so far: forget the SBX ones
    monkeypatch.setattr(
        sb3_models.ALGOS, "_cache", {k: v for k, v in classes.items() if "sbx" not in k}
    )
    policies = default_policies("compare")
    assert "shipped:ppo" in policies and "shipped:sbx_td3" not in policies
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "pendubot compare: skipped shipped:sbx_td3: algorithm sbx_td3 needs sbx: "
        "pip install 'pendubot[rl,sbx]' (sbx-rl and jax)"
    ]
    # named explicitly, it is an error that names the extra, before any work
    code = pendubot(["compare", "--policy", "shipped:sbx_td3", "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "pip install 'pendubot[rl,sbx]'" in err[0], err


# ------------------------------------------------------------------------------ the comparison
def _bc_job(run: Path, seed: int) -> dict:
    """A finished job of the comparison's ``bc`` method (its model a fixture PPO file)."""
    _ppo(run / "model.zip", seed, 0.5)
    _write(run / "config.json", {"hyperparams": PPO_HP, "bc_config": {"epochs": 1}})
    nominal = {"success_rate": 1.0, "rms_error_median": 0.005}
    curve = [{"env_steps": 0, "wall_time": 0.1, "rms_error_median": 0.01, "success_rate": 1.0,
              "mean_return": 5.0}]  # fmt: skip
    return {"method": "bc", "seed": seed, "algo": "ppo", "env_steps": 64, "rl_env_steps": 0,
            "expert_env_steps": 64, "train_wall_time": 1.0, "suite_version": "1",
            "suite": {"nominal": nominal}, "evaluated_model": str(run / "model.zip"),
            "eval_curve": curve}  # fmt: skip


def test_the_comparisons_ship_keeps_the_sweeps_entries_and_never_replaces_them(
    sweep, dest, level, tmp_path
):
    from benchmarks import rl_comparison as rc

    assert _run("--sweep", str(sweep), "--algos", "ppo", dest=dest) == 0
    before = json.loads((dest / "manifest.json").read_text())
    curves_before = json.loads((dest / "curves.json").read_text())
    ppo_bytes = (dest / "ppo.zip").read_bytes()
    out = tmp_path / "cmp"
    job = _bc_job(out / "runs" / "bc_s7", 7)
    results = {"expert": {"heldout_rms_error_median": LEVEL}, "methods": {"bc": {"jobs": [job]}}}
    _write(out / "results.json", results)
    manifest = rc.ship(rc.V2, out, [job], dest)
    after = json.loads((dest / "manifest.json").read_text())
    assert after == json.loads(json.dumps(manifest)) and after["note"] == sa.MANIFEST_NOTE
    assert after["agents"]["ppo"] == before["agents"]["ppo"]  # the sweep's, kept
    assert (dest / "ppo.zip").read_bytes() == ppo_bytes
    assert after["agents"]["bc"]["seed"] == 7  # the comparison's own, replaced
    assert (dest / "bc.zip").read_bytes() == (out / "runs" / "bc_s7" / "model.zip").read_bytes()
    # every other entry (the repository's: sac, sbx_td3 or td3, bc+dagger, ...) is not in this
    # run and is kept
    kept = [name for name in before["agents"] if name not in ("ppo", "bc")]
    assert {"bc+dagger", "bc+ppo", "residual"} <= set(kept)
    for name in kept:
        assert after["agents"][name] == before["agents"][name], name
    curves = json.loads((dest / "curves.json").read_text())
    assert curves["agents"]["ppo"] == curves_before["agents"]["ppo"]
    assert curves["agents"]["bc"]["seed"] == 7 and list(curves["agents"]) == list(after["agents"])
    v0_ppo = {**job, "method": "ppo"}  # the v0 record ships ppo: not over the sweep's
    with pytest.raises(ValueError, match="ppo was shipped from a sweep"):
        rc.ship(rc.V0, out, [v0_ppo], dest)
    assert (dest / "ppo.zip").read_bytes() == ppo_bytes
