"""Domain randomisation as a training option: the ``domain_randomization`` hyperparameter of
``pendubot train`` (any algorithm), its variant file, and ``pendubot sweep --config``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from stable_baselines3.common.callbacks import BaseCallback

from agents.evaluation.suite import default_suite
from agents.rl import callbacks
from agents.rl.config import TrainOptions, load_hyperparams, read_config
from agents.rl.randomized_vec_env import (
    DEFAULT_RANDOMIZATION,
    RandomizedSB3VecEnv,
    TrainingRandomization,
)
from agents.rl.train import train
from pendubot_env.params import PendubotParams

ROOT = Path(__file__).resolve().parents[1]
VARIANT = ROOT / "agents" / "hyperparams" / "variants" / "ppo_dr.yml"

#: A few hundred env-steps of a tiny net (sizes as in tests/test_sweep.py's TINY).
TINY = {
    "ppo": {"n_steps": 32, "batch_size": 64, "n_epochs": 1,
            "policy_kwargs": {"net_arch": [8, 8]}, "env_kwargs": {"episode_duration": 0.2}},
    "sac": {"learning_starts": 32, "buffer_size": 1000, "batch_size": 32, "gradient_steps": 1,
            "policy_kwargs": {"net_arch": [8, 8]}, "env_kwargs": {"episode_duration": 0.2}},
}  # fmt: skip
#: Two groups, two held-out randomised plants (the default ranges).
SMALL_DR = {"groups": 2, "eval_plants": 2}


def _nominal() -> PendubotParams:
    return PendubotParams()


# ------------------------------------------------------------------------- the option
@pytest.mark.parametrize(
    ("value", "error", "message"),
    [
        ("yes", TypeError, "must be true, false or a mapping"),
        ({"plant": 0.2}, ValueError, "unknown key(s) ['plant']"),
        ({"groups": 0}, ValueError, "groups must be an integer >= 1"),
        ({"groups": 2.5}, ValueError, "groups must be an integer"),
        ({"groups": True}, TypeError, "groups must be an integer"),
        ({"eval_plants": -1}, ValueError, "eval_plants must be an integer >= 0"),
        ({"alpha": [0.6, 0.15]}, ValueError, "low <= high"),
        ({"alpha": [0.0, 0.3]}, ValueError, "alpha must be > 0"),
        ({"alpha": "fast"}, TypeError, "alpha must be [low, high]"),
        ({"amplitude": [0.5, 1.7]}, ValueError, "amplitude"),
        ({"scale_ranges": {"mass": [0.8, 1.2]}}, ValueError, "unknown PendubotParams field"),
        ({"scale_ranges": {"m1": [0.0, 1.2]}}, ValueError, "factors must be > 0"),
        ({"scale_ranges": {"m1": [0.8]}}, TypeError, "scale_ranges.m1 must be [low, high]"),
        ({"scale_ranges": {"m1": ["a", 1.2]}}, TypeError, "scale_ranges.m1 must be [low, high]"),
        ({"value_ranges": [0.0, 0.01]}, TypeError, "value_ranges must be a mapping"),
        # lengths drawn on their own: l1 x0.8 with lc1 x1.2 puts the centre of mass off the link
        ({"scale_ranges": {"l1": [0.8, 1.2], "lc1": [0.8, 1.2]}, "tied": {}}, ValueError,
         "lc1 must be in"),
        ({"scale_ranges": {"m1": [0.8, 1.2]}, "tied": {"lc1": "l1"}}, ValueError,
         "needs a scale range"),
        ({"tied": ["lc1", "l1"]}, TypeError, "tied must be a mapping"),
    ],
)  # fmt: skip
def test_bad_values_are_refused_with_one_line(value, error, message):
    with pytest.raises(error) as info:
        load_hyperparams("ppo", {"domain_randomization": value})
    text = str(info.value)
    assert message in text and "\n" not in text and text.startswith("domain_randomization")


def test_true_is_the_default_ranges_and_a_mapping_replaces_some_of_them():
    hp, sources = load_hyperparams("ppo", {"domain_randomization": True})
    assert hp["domain_randomization"] == DEFAULT_RANDOMIZATION  # resolved: the grid sees it
    assert sources["domain_randomization"] == "--config"
    hp, _ = load_hyperparams("ppo", {"domain_randomization": {"groups": 4, "alpha": None}})
    assert hp["domain_randomization"]["groups"] == 4 and hp["domain_randomization"]["alpha"] is None
    assert hp["domain_randomization"]["scale_ranges"] == DEFAULT_RANDOMIZATION["scale_ranges"]
    off, _ = load_hyperparams("ppo", {"domain_randomization": False})
    assert TrainingRandomization.from_hyperparam(off["domain_randomization"]) is None
    default, _ = load_hyperparams("ppo")
    assert "domain_randomization" not in default  # off unless asked for: no env change


def test_the_default_ranges_cover_the_suites_reference_and_plant_categories():
    """Every plant of suite v1 (as factors of the nominal fields, or friction values) and
    every alpha and amplitude of its reference category lie inside the ranges; masses and
    lengths vary by at least +-20 %."""
    dr = TrainingRandomization.from_hyperparam(True)
    assert dr is not None
    nominal = _nominal()
    scale, value, tied = dr.scale_ranges, dr.value_ranges, dr.tied
    for field in ("m1", "m2", "l1", "l2"):
        assert scale[field][0] <= 0.8 and scale[field][1] >= 1.2, field
    assert tied == {"lc1": "l1", "lc2": "l2"}
    for cond in default_suite().conditions:
        p = cond.plant
        for field, (lo, hi) in scale.items():
            assert lo <= getattr(p, field) / getattr(nominal, field) <= hi, (cond.name, field)
        for field, (lo, hi) in value.items():
            assert lo <= getattr(p, field) <= hi, (cond.name, field)
        for field, source in tied.items():
            # the field's factor is its source's: the suite's lc2 x1.1 needs l2's range to hold 1.1
            factor = getattr(p, field) / getattr(nominal, field)
            lo, hi = scale[source]
            assert lo <= factor <= hi, (cond.name, field)
        assert isinstance(dr.alpha, list) and isinstance(dr.amplitude, list)
        assert dr.alpha[0] <= cond.alpha <= dr.alpha[1], cond.name
        amp = math.hypot(*cond.w0)
        # 1e-9: the suite's starts carry their amplitude through sin/cos of a drawn phase
        assert dr.amplitude[0] - 1e-9 <= amp <= dr.amplitude[1] + 1e-9, cond.name


# ------------------------------------------------------------------------- a training
class RecordTasks(BaseCallback):
    """The training env under the wrappers, and every task it drew."""

    def _on_training_start(self) -> None:
        self.base = self.training_env.unwrapped
        self.tasks: set = set(self.base.tasks)

    def _on_step(self) -> bool:
        self.tasks.update(self.base.tasks)
        return True


def _assert_within_ranges(params: PendubotParams, exo=None) -> None:
    nominal, dr = _nominal(), DEFAULT_RANDOMIZATION
    # 1e-12: factors are products of two floats
    for field, (lo, hi) in dr["scale_ranges"].items():
        assert lo - 1e-12 <= getattr(params, field) / getattr(nominal, field) <= hi + 1e-12
    for field, source in dr["tied"].items():
        mine = getattr(params, field) / getattr(nominal, field)
        assert math.isclose(mine, getattr(params, source) / getattr(nominal, source))
    for field, (lo, hi) in dr["value_ranges"].items():
        assert lo <= getattr(params, field) <= hi
    if exo is not None:
        assert dr["alpha"][0] <= exo.alpha <= dr["alpha"][1]
        assert dr["amplitude"][0] <= exo.amplitude <= dr["amplitude"][1]


def test_with_nothing_to_draw_the_training_env_steps_as_the_nominal_one_within_a_block():
    """The option's plumbing adds nothing but the draws: with empty ranges and the env's
    reference, ``RandomizedSB3VecEnv`` (2 groups) gives the nominal ``PendubotSB3VecEnv``'s
    observations, rewards and dones bit for bit, from the same seed and actions, until its
    first block ends (200 steps of a 2-s episode), where every row restarts."""
    import numpy as np

    from agents.rl.vec_env import PendubotSB3VecEnv
    from pendubot_env import ENV_ID_V2, ENV_KWARGS

    dr = TrainingRandomization.from_hyperparam(
        {"scale_ranges": {}, "tied": {}, "value_ranges": {}, "alpha": None, "amplitude": None,
         "groups": 2}
    )  # fmt: skip
    assert dr is not None
    kw = {**ENV_KWARGS[ENV_ID_V2], "episode_duration": 2.0}
    nominal = PendubotSB3VecEnv(8, full_info=False, episode_info=True, **kw)
    drawn = RandomizedSB3VecEnv(8, full_info=False, episode_info=True, **dr.vec_env_kwargs(), **kw)
    nominal.seed(3)
    drawn.seed(3)
    assert np.array_equal(nominal.reset(), drawn.reset())
    rng = np.random.default_rng(0)
    for _ in range(199):
        act = rng.uniform(-1, 1, (8, 1)).astype(np.float32)
        a, b = nominal.step(act), drawn.step(act)
        for x, y in zip(a[:3], b[:3], strict=True):
            assert np.array_equal(x, y)


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_tiny_training_runs_on_randomised_tasks_and_evaluates_on_perturbed_plants(
    tmp_path, monkeypatch, algo
):
    seen: list[tuple[list[PendubotParams], int]] = []
    real = callbacks.evaluate_starts

    def spy(policy, x0, w0, env_kwargs, plants=None):
        out = real(policy, x0, w0, env_kwargs, plants)
        seen.append((list(plants or []), out["episodes"]))
        return out

    monkeypatch.setattr(callbacks, "evaluate_starts", spy)
    record = RecordTasks()
    cfg = {**TINY[algo], "domain_randomization": SMALL_DR}
    opts = TrainOptions(algo=algo, out=tmp_path / algo, config=cfg, timesteps=256, n_envs=4,
                        eval_episodes=2, eval_freq=128, eval_duration=0.3,
                        progress_bar=False)  # fmt: skip
    train(opts, callbacks=[record])
    assert isinstance(record.base, RandomizedSB3VecEnv) and record.base.n_groups == 2
    # 64 vector steps, 20-step blocks: 4 draws of 2 groups
    assert len(record.tasks) >= 6
    for params, exo in record.tasks:
        _assert_within_ranges(params, exo)
    assert len({p for p, _ in record.tasks}) == len(record.tasks)  # really drawn
    assert seen, "no evaluation ran"
    for plants, episodes in seen:
        assert plants[0] == _nominal() and len(plants) == 3 and len(set(plants)) == 3
        for p in plants[1:]:
            _assert_within_ranges(p)
        assert episodes == 2 * 3  # every start on every plant
    config = json.loads((tmp_path / algo / "config.json").read_text())
    assert config["hyperparams"]["domain_randomization"]["groups"] == 2


@pytest.mark.parametrize(
    ("argv", "config", "message"),
    [
        ([], {"domain_randomization": {"groups": 3}}, "groups (3) must divide n_envs (4)"),
        ([], {"domain_randomization": {"plant": 0.2}}, "unknown key(s) ['plant']"),
        (["--residual"], {"domain_randomization": True}, "cannot be combined with --residual"),
    ],
)
def test_cli_bad_randomisation_is_one_line_exit_2_before_any_work(
    tmp_path, capsys, argv, config, message
):
    from agents.cli import main

    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({**TINY["ppo"], **config}))
    out = tmp_path / "run"
    rc = main(["train", "--algo", "ppo", "--timesteps", "64", "--n-envs", "4", "--config",
               str(cfg), "--out", str(out), "--quiet", *argv])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and message in err, err
    assert not out.exists()


def test_the_variant_file_is_the_default_randomisation_with_a_source_for_every_value():
    config = read_config(VARIANT)
    assert set(config) == {"domain_randomization"}  # a variant of ppo.yml, nothing else
    assert config["domain_randomization"] == DEFAULT_RANDOMIZATION
    lines = [
        line for line in VARIANT.read_text().splitlines() if line.startswith("    ") and ":" in line
    ]
    assert len(lines) == len(DEFAULT_RANDOMIZATION)
    assert all(" # ours: " in line for line in lines)


# ------------------------------------------------------------------------- the sweep
@pytest.mark.parametrize(
    ("configs", "message"),
    [
        (["ppo"], "must be ALGO=FILE"),
        (["dqn={variant}"], "--config dqn="),
        (["sac={variant}"], "sac is not in --algos (ppo)"),
        (["ppo={variant}", "PPO={variant}"], "ppo given twice"),
        (["ppo={missing}"], "not found"),
        (["ppo={bad}"], "unknown key(s) ['plant']"),
        (["ppo={bc}"], "no 'bc' settings"),
        # checked as pendubot train checks it, before the first job (not in every job)
        (["ppo={badhp}"], "net_arch.pi[0] must be an integer >= 1"),
        (["ppo={groups}"], "groups (3) must divide n_envs (256)"),
    ],
)
def test_sweep_config_errors_are_one_line_exit_2_before_any_job(tmp_path, capsys, configs, message):
    from agents.cli import main

    bad = tmp_path / "bad.yml"
    bad.write_text("domain_randomization: {plant: 0.2}\n")
    bc = tmp_path / "bc.json"
    bc.write_text(json.dumps({"bc": {"epochs": 2}}))
    badhp = tmp_path / "badhp.json"
    badhp.write_text(json.dumps({"policy_kwargs": {"net_arch": [-1]}}))
    groups = tmp_path / "groups.yml"
    groups.write_text("domain_randomization: {groups: 3}\n")
    paths = {"variant": VARIANT, "missing": tmp_path / "none.yml", "bad": bad, "bc": bc,
             "badhp": badhp, "groups": groups}  # fmt: skip
    args = []
    for c in configs:
        args += ["--config", c.format(**paths)]
    out = tmp_path / "sweep"
    rc = main(["sweep", "--algos", "ppo", "--seeds", "0", *args, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and message in err, err
    assert err.startswith("pendubot sweep: error:")
    assert not out.exists()


def test_sweep_config_reaches_the_grid_identity(tmp_path, monkeypatch):
    import agents.rl.sweep as sweep
    from agents.cli import main

    got = {}

    def fake_run_sweep(spec, **kw):
        got["spec"] = spec
        return sweep.SweepOutcome(results=[], wall_time=0.0)

    monkeypatch.setattr(sweep, "run_sweep", fake_run_sweep)
    argv = ["sweep", "--algos", "ppo,td3", "--seeds", "0,1", "--config", f"ppo={VARIANT}",
            "--out", str(tmp_path / "s")]  # fmt: skip
    assert main(argv) == 0
    spec = got["spec"]
    assert spec.config == {"ppo": read_config(VARIANT)}
    hps = spec.identity()["hyperparameters"]
    assert hps["ppo"]["domain_randomization"] == DEFAULT_RANDOMIZATION
    assert "domain_randomization" not in hps["td3"]
    # the variant is another grid than the plain entry: its jobs have another identity
    plain = sweep.SweepSpec(algos=("ppo",), seeds=(0,), out=tmp_path / "p")
    assert sweep.job_digest(spec.identity(), "ppo") != sweep.job_digest(plain.identity(), "ppo")


@pytest.mark.slow
def test_a_sweep_job_trains_with_the_configs_randomisation(tmp_path):
    from agents.rl.sweep import SweepSpec, read_configs, run_sweep

    variant = tmp_path / "variant.yml"
    variant.write_text(
        "PendubotTrack-v2:\n"
        "  n_steps: 32\n  batch_size: 64\n  n_epochs: 1\n  n_envs: 4\n"
        '  policy_kwargs: "dict(net_arch=[8, 8])"\n'
        "  env_kwargs: {episode_duration: 0.2}\n"
        "  domain_randomization: {groups: 2, eval_plants: 1}\n"
    )
    config = read_configs([f"ppo={variant}"], ("ppo",))
    spec = SweepSpec(algos=("ppo",), seeds=(0,), out=tmp_path / "s", timesteps=128,
                     config=config, eval_episodes=1, eval_freq=128, eval_duration=0.3,
                     suite="none")  # fmt: skip
    outcome = run_sweep(spec, workers=1)
    assert outcome.count("complete") == 1, outcome.results
    run = tmp_path / "s" / "ppo" / "s0"
    result = json.loads((run / "result.json").read_text())
    assert result["hyperparameters"]["domain_randomization"]["groups"] == 2
    grid = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert grid["hyperparameters"]["ppo"]["domain_randomization"]["eval_plants"] == 1
