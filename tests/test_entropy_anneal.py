"""``entropy_anneal``: a maximum-entropy learner's target entropy stays the run's own until the
schedule's start, then follows the schedule before every rollout, and the learned temperature
answers to it (SB3 and SBX); what has no learned temperature is refused before any file."""

from __future__ import annotations

import pytest
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback

from agents.outputs import UsageError
from agents.rl.config import TrainOptions
from agents.rl.exploration import EntropyAnneal, EntropySchedule
from agents.rl.train import train
from agents.rl.vec_env import PendubotSB3VecEnv
from pendubot_env.config import V2_REWARD

TOTAL = 8 * 32  # 8 rollouts of 4 envs x 8 steps


def test_the_schedule_is_linear_from_its_start_to_the_end():
    s = EntropySchedule(start=0.5, from_target_entropy=-1.0, final_target_entropy=-5.0)
    assert s.target_at(0.0) is None and s.target_at(0.4999) is None
    assert s.target_at(0.5) == -1.0
    assert s.target_at(0.75) == pytest.approx(-3.0, abs=1e-15)
    assert s.target_at(1.0) == -5.0
    given = {"start": 0.5, "from_target_entropy": -1, "final_target_entropy": -5}
    assert EntropySchedule.from_hyperparam(given) == s
    assert EntropySchedule.from_hyperparam(None) is None


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        ({"start": -0.1, "from_target_entropy": -1, "final_target_entropy": -2}, ValueError,
         r"\[0, 1\)"),
        ({"start": 0.5, "from_target_entropy": -1, "final_target_entropy": float("inf")},
         ValueError, "finite"),
        ({"start": 0.5, "from_target_entropy": "auto", "final_target_entropy": -2}, TypeError,
         "a number"),
        ({"start": 0.5, "final_target_entropy": -2}, ValueError,
         r"missing \['from_target_entropy'\]"),
        ([0.5, -1, -2], TypeError, "must be a mapping"),
    ],
)  # fmt: skip
def test_bad_schedules_are_clear_errors(value, error, match):
    with pytest.raises(error, match=match):
        EntropySchedule.from_hyperparam(value)


class _Record(BaseCallback):
    """The target entropy at each rollout's start, after the annealing callback."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[tuple[int, float]] = []

    def _on_rollout_start(self) -> None:
        self.seen.append((self.model.num_timesteps, float(self.model.target_entropy)))

    def _on_step(self) -> bool:
        return True


def _run(cls, final: float, **kw):
    """``cls`` (SB3's or SBX's SAC) for TOTAL env-steps, with the target annealed from its own
    -1 (auto, one action) at half-way to ``final``; the model and the recorded targets."""
    venv = PendubotSB3VecEnv(4, episode_duration=0.2, **V2_REWARD)
    model = cls("MlpPolicy", venv, train_freq=8, gradient_steps=8, learning_starts=32,
                batch_size=32, learning_rate=3e-2, seed=0, policy_kwargs={"net_arch": [8]},
                **kw)  # fmt: skip
    assert float(model.target_entropy) == -1.0
    rec = _Record()
    schedule = EntropySchedule(start=0.5, from_target_entropy=-1.0, final_target_entropy=final)
    model.learn(TOTAL, callback=[EntropyAnneal(schedule), rec])
    return model, rec.seen


def _ent_coef(model) -> float:
    if hasattr(model, "log_ent_coef"):  # SB3
        return float(model.log_ent_coef.detach().exp()[0])
    return float(model.ent_coef.apply({"params": model.ent_coef_state.params}))  # SBX


def _check(cls, **kw):
    """The targets follow the schedule from half-way (to float32 precision: SBX's own target
    is a float32), and the temperature answers. The run annealed up to +20 is compared with
    one whose target stays -1, identical before the start: the temperature's gradient is
    ``entropy - target``, and Adam steps by its sign more than by its size, so the sure
    test is a target above any entropy a squashed one-dimensional policy can have (ln 2),
    which turns the sign and must leave the annealed run's temperature above the flat
    run's."""
    high, seen = _run(cls, 20.0, **kw)
    flat, seen_flat = _run(cls, -1.0, **kw)
    before = [v for k, v in seen if k / TOTAL < 0.5]
    after = [(k, v) for k, v in seen if k / TOTAL >= 0.5]
    assert len(before) == 4 and len(after) == 4 and set(before) == {-1.0}
    for k, v in after:
        expected = -1.0 + (20.0 + 1.0) * (k / TOTAL - 0.5) / 0.5
        assert v == pytest.approx(expected, rel=1e-6)
    assert [v for _, v in seen_flat] == [-1.0] * 8
    assert _ent_coef(high) > _ent_coef(flat)


def test_sb3_sac_follows_the_schedule_and_its_temperature_answers():
    _check(SAC, device="cpu")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["SAC", "CrossQ"])
def test_sbx_follows_the_schedule_and_its_temperature_answers(name):
    """The same on SBX's SAC and CrossQ, whose compiled updates take the target as an
    argument."""
    import sbx

    _check(getattr(sbx, name))


def _opts(out, algo="sac", **cfg):
    config = {"train_freq": 8, "gradient_steps": 1, "learning_starts": 32, "batch_size": 32,
              "policy_kwargs": {"net_arch": [8]}, "env_kwargs": {"episode_duration": 0.3},
              "entropy_anneal": {"start": 0.5, "from_target_entropy": -1.0,
                                 "final_target_entropy": -3.0},
              **cfg}  # fmt: skip
    config = {k: v for k, v in config.items() if v is not None}
    return TrainOptions(algo=algo, out=out, config=config, timesteps=256, n_envs=4,
                        eval_episodes=1, eval_freq=128, eval_duration=0.3,
                        progress_bar=False)  # fmt: skip


def test_pendubot_train_anneals_and_refuses_what_has_no_learned_temperature(tmp_path):
    """The saved model holds the target of the last rollout's start: 256 env-steps with an
    update every 8 (``train_freq`` counts env-steps), so the last rollout starts at 248,
    progress 0.96875, and the target is -1 + (-2) * 0.9375 = -2.875. Read from SB3's JSON
    ``data`` member: :func:`load_agent` loads for prediction only and does not keep it."""
    import json
    import zipfile

    res = train(_opts(tmp_path / "run"))
    with zipfile.ZipFile(res.model_path) as z:
        saved = json.loads(z.read("data"))["target_entropy"]
    assert saved == pytest.approx(-2.875, abs=1e-12)
    with pytest.raises(UsageError, match="learned temperature"):
        train(_opts(tmp_path / "fixed", ent_coef=0.1))
    with pytest.raises(UsageError, match="for sac, tqc and crossq"):
        train(_opts(tmp_path / "td3", algo="td3"))
    with pytest.raises(UsageError, match="missing"):
        train(_opts(tmp_path / "bad", entropy_anneal={"start": 0.5}))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no file for a refused run


@pytest.mark.parametrize("algo", ["sbx_td3", "sbx_crossq"])
def test_a_schedule_sbx_would_not_follow_is_refused(tmp_path, algo):
    """The premise, read from the installed SBX: these learners' ``train`` never calls
    ``_update_learning_rate`` (SAC's does), so a ``lin_`` rate would be a constant; pendubot
    train says so before any file, through the check that sweep and tune share."""
    import inspect

    from agents.algos import ALGORITHMS, get_algo

    assert "_update_learning_rate" not in inspect.getsource(get_algo(algo).sb3_class().train)
    assert "_update_learning_rate" in inspect.getsource(get_algo("sbx_sac").sb3_class().train)
    assert {a for a, spec in ALGORITHMS.items() if not spec.lr_schedule} == {
        "sbx_td3",
        "sbx_crossq",
    }
    # the shared check of train, sweep and tune refuses it, and accepts SAC's
    from agents.rl.checks import check_hyperparams
    from agents.rl.config import load_hyperparams

    def scheduled(name):
        return {**load_hyperparams(name)[0], "learning_rate": "lin_0.001"}

    check_hyperparams("sbx_sac", scheduled("sbx_sac"))
    with pytest.raises(ValueError, match="does not apply a learning-rate schedule"):
        check_hyperparams(algo, scheduled(algo))
    opts = _opts(tmp_path / "run", algo=algo, entropy_anneal=None, learning_rate="lin_0.001")
    with pytest.raises(UsageError, match="does not apply a learning-rate schedule"):
        train(opts)
    assert not (tmp_path / "run").exists()
