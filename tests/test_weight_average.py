"""The ``weight_average`` hyperparameter: the running mean of an off-policy actor's weights,
what is evaluated and saved with it, and how a resumed run goes on with it.

The runs are a few hundred env-steps: these tests check what is averaged and when, never
learning."""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sbx
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from tiny_runs import RUN, TINY
from training_callbacks import InterruptAt

from agents.outputs import UsageError
from agents.policies.sb3_models import load_agent
from agents.rl.callbacks import TrackingEvalCallback, eval_starts
from agents.rl.config import TrainOptions, resolve_config
from agents.rl.train import TrainingInterrupted, train
from agents.rl.vec_env import PendubotSB3VecEnv
from agents.rl.weight_average import (
    WeightAverage,
    WeightAverageSchedule,
    actor_weights,
    set_actor_weights,
)

#: from half-way (env-step 256 of 512) at every env-step: 257 samples, 256..512
EVERY_STEP = {"start": 0.5, "every": 1}
#: ... with the normalisation frozen from env-step 256 on
FROZEN = {**EVERY_STEP, "freeze_normalization": True}
#: the observations normalised (what FROZEN freezes), the rewards not
NORM_OBS = {"norm_obs": True, "norm_reward": False}


class Statistics(BaseCallback):
    """The run's observation statistics (mean, var, count) after every env-step, by step
    count, read from its ``VecNormalize`` independently of :class:`WeightAverage`."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}

    def _on_step(self) -> bool:
        vn = self.model.get_vec_normalize_env()
        assert vn is not None
        rms = vn.obs_rms
        self.seen[int(self.num_timesteps)] = (rms.mean.copy(), rms.var.copy(), float(rms.count))
        return True


def _saved_statistics(run: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """The observation statistics of a run's ``vecnormalize.pkl``."""
    with (run / "vecnormalize.pkl").open("rb") as f:
        rms = pickle.load(f).obs_rms
    return rms.mean, rms.var, float(rms.count)


def _assert_statistics(got: tuple[Any, ...], want: tuple[Any, ...]) -> None:
    """Equal to the bit: frozen statistics are not recomputed, only kept."""
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert got[2] == want[2]


class Iterates(BaseCallback):
    """The actor's weights at every env-step from ``first`` on, by step count: recorded
    independently of :class:`WeightAverage`, in the same steps' callbacks."""

    def __init__(self, first: int) -> None:
        super().__init__()
        self.first = first
        self.seen: dict[int, dict[str, np.ndarray]] = {}

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.first:
            self.seen[int(self.num_timesteps)] = actor_weights(self.model)
        return True


def _mean(iterates: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.mean([w[k] for w in iterates], axis=0) for k in iterates[0]}


def _assert_weights(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    """Equal up to the float32 the actor keeps them in: a relative 1e-6 is 8 units in the last
    place of float32 (the running mean and ``np.mean`` sum in other orders, in float64)."""
    assert sorted(got) == sorted(want)
    for k in want:
        np.testing.assert_allclose(got[k], want[k], rtol=1e-6, atol=1e-7, err_msg=k)


def _td3_opts(
    out: Path,
    schedule: dict[str, Any] | None = None,
    normalize: dict[str, bool] | None = None,
    **kw: Any,
) -> TrainOptions:
    cfg = {**TINY["td3"], "weight_average": schedule or EVERY_STEP}
    if normalize is not None:
        cfg["normalize"] = normalize
    return TrainOptions(algo="td3", out=out, config=cfg, **{**RUN, **kw})


# ------------------------------------------------------------------------ the hyperparameter
@pytest.mark.parametrize(
    ("value", "error", "message"),
    [
        ([0.5, 10], TypeError, "must be a mapping of"),
        ({"start": 0.5}, ValueError, r"missing \['every'\]"),
        ({"start": 0.5, "every": 1, "decay": 0.9}, ValueError, r"unknown \['decay'\]"),
        ({"start": 1.0, "every": 1}, ValueError, r"start must be in \[0, 1\), got 1.0"),
        ({"start": -0.1, "every": 1}, ValueError, r"start must be in \[0, 1\)"),
        ({"start": float("nan"), "every": 1}, ValueError, r"start must be in \[0, 1\)"),
        ({"start": True, "every": 1}, TypeError, "start must be a number"),
        ({"start": 0.5, "every": 0}, ValueError, "every must be >= 1 env-step, got 0"),
        ({"start": 0.5, "every": 2.5}, TypeError, "every must be an integer"),
        (
            {"start": 0.5, "every": 1, "freeze_normalization": "yes"},
            TypeError,
            "freeze_normalization must be true or false, got 'yes'",
        ),
    ],
)
def test_the_schedule_refuses_a_bad_value_in_one_line(value, error, message):
    with pytest.raises(error, match=message) as exc:
        WeightAverageSchedule.from_hyperparam(value)
    assert len(str(exc.value).splitlines()) == 1


def test_the_schedule_reads_start_and_every_and_none_is_off():
    assert WeightAverageSchedule.from_hyperparam(None) is None
    assert WeightAverageSchedule.from_hyperparam({"start": 0.8, "every": 1000}) == (
        WeightAverageSchedule(start=0.8, every=1000)
    )
    assert WeightAverageSchedule(start=0.8, every=1000).freeze_normalization is False
    frozen = {"start": 0.8, "every": 1000, "freeze_normalization": True}
    assert WeightAverageSchedule.from_hyperparam(frozen) == (
        WeightAverageSchedule(start=0.8, every=1000, freeze_normalization=True)
    )


def test_a_run_config_refuses_it_for_a_learner_without_a_separate_actor(tmp_path):
    opts = TrainOptions(algo="ppo", out=tmp_path, config={"weight_average": EVERY_STEP})
    with pytest.raises(UsageError, match="weight_average is for the learners with a separate"):
        resolve_config(opts)
    bad = TrainOptions(algo="td3", out=tmp_path, config={"weight_average": {"start": 2}})
    with pytest.raises(UsageError, match=r"missing \['every'\]"):
        resolve_config(bad)
    assert resolve_config(_td3_opts(tmp_path)).weights == WeightAverageSchedule(0.5, 1)
    # freezing a normalisation that the run does not have: refused before any work
    unnormalised = _td3_opts(tmp_path, FROZEN)
    with pytest.raises(UsageError, match="freeze_normalization needs a normalised run") as exc:
        resolve_config(unnormalised)
    assert len(str(exc.value).splitlines()) == 1
    assert resolve_config(_td3_opts(tmp_path, FROZEN, normalize=NORM_OBS)).weights == (
        WeightAverageSchedule(0.5, 1, freeze_normalization=True)
    )
    # "normalised" as the training reads `normalize`: an empty mapping is both switches on,
    # both switches off is none, and a bad value is the training's own one-line error
    assert resolve_config(_td3_opts(tmp_path, FROZEN, normalize={})).weights is not None
    off = {"norm_obs": False, "norm_reward": False}
    with pytest.raises(UsageError, match="freeze_normalization needs a normalised run"):
        resolve_config(_td3_opts(tmp_path, FROZEN, normalize=off))
    with pytest.raises(UsageError, match="normalize must be a bool or") as exc:
        resolve_config(_td3_opts(tmp_path, FROZEN, normalize={"norm_obs": True, "clip": 5}))
    assert len(str(exc.value).splitlines()) == 1


# ------------------------------------------------------------------------ the actor's weights
def _sb3_td3() -> TD3:
    return TD3("MlpPolicy", PendubotSB3VecEnv(1), policy_kwargs={"net_arch": [8, 8]}, seed=0)


def _sbx_crossq() -> Any:
    return sbx.CrossQ(
        "MlpPolicy", PendubotSB3VecEnv(1), buffer_size=10, policy_kwargs={"net_arch": [8, 8]}
    )


@pytest.mark.parametrize("make", [_sb3_td3, _sbx_crossq], ids=["sb3_td3", "sbx_crossq"])
def test_the_actor_weights_are_read_and_put_back_and_change_the_action(make):
    model = make()
    own = actor_weights(model)
    obs = np.full((1, 6), 0.3, dtype=np.float32)
    before = model.predict(obs, deterministic=True)[0]
    shifted = {k: v + 0.25 for k, v in own.items()}
    set_actor_weights(model, shifted)
    _assert_weights(actor_weights(model), shifted)
    assert not np.array_equal(model.predict(obs, deterministic=True)[0], before)
    set_actor_weights(model, own)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], before)
    with pytest.raises(ValueError, match="weights are for another actor"):
        set_actor_weights(model, {**own, "extra": np.zeros(1)})
    key = next(iter(own))
    with pytest.raises(ValueError, match=f"{key} has shape"):
        set_actor_weights(model, {**own, key: np.zeros(7)})


def test_crossq_s_running_statistics_are_averaged_and_its_step_counters_kept():
    model = _sbx_crossq()
    own = actor_weights(model)
    stats = [k for k in own if k.startswith("batch_stats/")]
    assert stats and all(k.endswith(("/mean", "/var")) for k in stats)  # floats only
    steps_before = model.policy.actor_state.batch_stats["BatchRenorm_0"]["steps"]
    set_actor_weights(model, {k: v + 1.0 for k, v in own.items()})
    assert model.policy.actor_state.batch_stats["BatchRenorm_0"]["steps"] == steps_before


def test_a_sb3_policy_without_a_separate_actor_is_refused():
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", PendubotSB3VecEnv(1), n_steps=8, batch_size=8)
    with pytest.raises(ValueError, match="needs a policy with a separate actor"):
        actor_weights(model)


def test_the_averaged_context_holds_the_mean_and_puts_the_own_weights_back():
    model = _sb3_td3()
    own = actor_weights(model)
    average = WeightAverage(WeightAverageSchedule(0.0, 1))
    average.init_callback(model)
    with average.averaged():  # no sample yet: the model's own
        _assert_weights(actor_weights(model), own)
    a = {k: v + 1.0 for k, v in own.items()}
    b = {k: v - 3.0 for k, v in own.items()}
    average.add(a)
    average.add(b)
    with average.averaged():
        _assert_weights(actor_weights(model), {k: v - 1.0 for k, v in own.items()})
    _assert_weights(actor_weights(model), own)
    with pytest.raises(RuntimeError), average.averaged():
        raise RuntimeError  # put back on an exception too
    _assert_weights(actor_weights(model), own)


def test_an_evaluation_and_its_best_model_are_of_the_weights_context(tmp_path):
    """The evaluation callback builds the policy it evaluates, and saves the best model,
    inside its ``weights`` context: both see the average, and the model's own weights are
    back afterwards."""
    model = _sb3_td3()
    model.set_logger(Logger(folder=None, output_formats=[]))
    own = actor_weights(model)
    average = WeightAverage(WeightAverageSchedule(0.0, 1))
    average.init_callback(model)
    average.add({k: v + 0.5 for k, v in own.items()})
    seen: dict[str, dict[str, np.ndarray]] = {}

    class Zero:
        """No torque: what is evaluated does not matter here, only when it was built."""

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 1)), None

    def policy(m: Any) -> Zero:
        seen["evaluated"] = actor_weights(m)
        return Zero()

    def save(path: Path) -> Path:
        seen["saved"] = actor_weights(model)
        return path

    x0, w0 = eval_starts(1, {"episode_duration": 0.5})
    cb = TrackingEvalCallback(
        x0=x0, w0=w0, env_kwargs={"episode_duration": 0.5}, eval_freq=10, run_dir=tmp_path,
        save=save, normalize_obs=None, step_offset=0, t0=0.0, policy=policy,
        weights=average.averaged,
    )  # fmt: skip
    cb.init_callback(model)
    cb.evaluate()
    want = {k: v + 0.5 for k, v in own.items()}
    _assert_weights(seen["evaluated"], want)
    _assert_weights(seen["saved"], want)
    _assert_weights(actor_weights(model), own)


# ------------------------------------------------------------------------ in a run
def test_the_final_model_is_the_mean_of_the_iterates_from_start_on(tmp_path):
    iterates = Iterates(first=256)
    res = train(_td3_opts(tmp_path / "r"), callbacks=[iterates])
    assert res.rl_env_steps == 512 and sorted(iterates.seen) == list(range(256, 513))
    want = _mean(list(iterates.seen.values()))
    final = load_agent("td3", tmp_path / "r" / "model.zip").model
    _assert_weights(actor_weights(final), want)
    # the learner moved over the window, so the mean is not the last iterate: a run that
    # saved its own weights would fail above
    last = iterates.seen[512]
    assert max(np.abs(last[k] - want[k]).max() for k in want) > 1e-3
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["weight_average"] == {"samples": 257, "first": 256, "last": 512}


def test_every_k_env_steps_samples_every_kth(tmp_path):
    iterates = Iterates(first=384)
    train(_td3_opts(tmp_path / "r", {"start": 0.75, "every": 32}), callbacks=[iterates])
    want = _mean([iterates.seen[s] for s in range(384, 513, 32)])  # 384, 416, ..., 512
    _assert_weights(actor_weights(load_agent("td3", tmp_path / "r" / "model.zip").model), want)
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["weight_average"] == {"samples": 5, "first": 384, "last": 512}


def test_a_resumed_run_goes_on_with_the_average_as_at_its_checkpoint(tmp_path):
    """Interrupted at env-step 300, inside a rollout of 8: the checkpoint is of the rollout's
    start (296), and so is its average (the 41 samples of steps 256..296), not the 45 taken
    by step 300, whose rollout the resumed run collects again. The resumed run then counts
    the same 257 samples as an uninterrupted one, and its mean weighs the checkpoint's
    average by its 41 samples."""
    out = tmp_path / "r"
    with pytest.raises(TrainingInterrupted):
        train(_td3_opts(out), callbacks=[InterruptAt(300)])
    latest = json.loads((out / "checkpoint" / "latest.json").read_text())
    assert latest["state"]["rl_env_steps"] == 296
    with np.load(out / "checkpoint" / latest["generation"] / "arrays.npz") as npz:
        assert (int(npz["samples"]), int(npz["first"]), int(npz["last"])) == (41, 256, 296)
        before = {k[4:]: npz[k] for k in npz.files if k.startswith("avg/")}
    iterates = Iterates(first=297)
    train(_td3_opts(out, resume=True), callbacks=[iterates])
    assert sorted(iterates.seen) == list(range(297, 513))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["weight_average"] == {"samples": 257, "first": 256, "last": 512}
    after = [iterates.seen[s] for s in range(297, 513)]
    want = {k: (41 * before[k] + np.sum([w[k] for w in after], axis=0)) / 257 for k in before}
    _assert_weights(actor_weights(load_agent("td3", out / "model.zip").model), want)


def test_freeze_normalization_holds_the_statistics_of_the_first_sample(tmp_path):
    """With ``freeze_normalization`` the statistics move up to env-step 256 (the first sample)
    and not after it; the run's ``vecnormalize.pkl`` and ``model.zip`` keep them. The same run
    without it goes on updating them to the end."""
    stats = Statistics()
    train(_td3_opts(tmp_path / "r", FROZEN, normalize=NORM_OBS), callbacks=[stats])
    frozen = stats.seen[256]
    assert not np.array_equal(stats.seen[255][0], frozen[0])  # still moving before
    for step in range(256, 513):
        _assert_statistics(stats.seen[step], frozen)
    _assert_statistics(_saved_statistics(tmp_path / "r"), frozen)
    meta = json.loads((tmp_path / "r" / "summary.json").read_text())["weight_average"]
    assert meta == {"samples": 257, "first": 256, "last": 512, "normalization_frozen": 256}
    with zipfile.ZipFile(tmp_path / "r" / "model.zip") as z:  # the shipped file's own record
        record = json.loads(z.read("pendubot.json"))["obs_normalization"]
    np.testing.assert_array_equal(record["mean"], frozen[0])
    np.testing.assert_array_equal(record["var"], frozen[1])
    moving = Statistics()
    train(_td3_opts(tmp_path / "m", EVERY_STEP, normalize=NORM_OBS), callbacks=[moving])
    assert moving.seen[512][2] > frozen[2]
    assert not np.array_equal(moving.seen[512][0], frozen[0])


def test_a_resumed_run_keeps_the_normalisation_frozen_at_its_first_sample(tmp_path):
    """Interrupted at env-step 300 (checkpoint at 296, after the freeze at 256): the resumed
    run starts frozen, before its first step, with the statistics of the freeze, and records
    the freeze's step, not its own start."""
    out = tmp_path / "r"
    first = Statistics()
    with pytest.raises(TrainingInterrupted):
        train(_td3_opts(out, FROZEN, normalize=NORM_OBS), callbacks=[first, InterruptAt(300)])
    stats = Statistics()
    train(_td3_opts(out, FROZEN, normalize=NORM_OBS, resume=True), callbacks=[stats])
    assert sorted(stats.seen) == list(range(297, 513))
    for step in stats.seen:
        _assert_statistics(stats.seen[step], first.seen[256])
    _assert_statistics(_saved_statistics(out), first.seen[256])
    meta = json.loads((out / "summary.json").read_text())["weight_average"]
    assert meta == {"samples": 257, "first": 256, "last": 512, "normalization_frozen": 256}


@pytest.mark.slow
def test_an_sbx_crossq_run_ships_the_mean_of_its_actor_and_running_statistics(tmp_path):
    """SBX's CrossQ: the parameters and the batch renormalisation's running statistics of the
    shipped actor are the means of the iterates' (read back from ``model.zip``)."""
    cfg = {**TINY["td3"], "learning_rate": 0.001, "weight_average": EVERY_STEP}
    iterates = Iterates(first=256)
    opts = TrainOptions(algo="sbx_crossq", out=tmp_path / "r", config=cfg, **RUN)
    train(opts, callbacks=[iterates])
    want = _mean(list(iterates.seen.values()))
    assert any(k.startswith("batch_stats/") for k in want)
    final = load_agent("sbx_crossq", tmp_path / "r" / "model.zip").model
    _assert_weights(actor_weights(final), want)
    assert max(np.abs(iterates.seen[512][k] - want[k]).max() for k in want) > 1e-3
