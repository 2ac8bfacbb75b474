"""``exploration_anneal``: PPO's log std is learned until the schedule's start, then set to the
schedule before every rollout and no longer learned; bad values are one-line errors."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from agents.outputs import UsageError
from agents.rl.config import TrainOptions
from agents.rl.exploration import ExplorationAnneal, ExplorationSchedule
from agents.rl.train import train
from agents.rl.vec_env import PendubotSB3VecEnv
from pendubot_env.config import V2_REWARD


def test_the_schedule_is_linear_from_its_start_to_the_end():
    s = ExplorationSchedule(start=0.5, from_log_std=-1.0, final_log_std=-3.0)
    assert s.log_std_at(0.0) is None and s.log_std_at(0.4999) is None
    assert s.log_std_at(0.5) == -1.0
    assert s.log_std_at(0.75) == pytest.approx(-2.0, abs=1e-15)
    assert s.log_std_at(1.0) == -3.0
    given = {"start": 0.5, "from_log_std": -1, "final_log_std": -3}  # ints become floats
    assert ExplorationSchedule.from_hyperparam(given) == s
    assert ExplorationSchedule.from_hyperparam(None) is None


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        ({"start": 1.0, "from_log_std": -1, "final_log_std": -2}, ValueError, r"\[0, 1\)"),
        ({"start": 0.5, "from_log_std": float("nan"), "final_log_std": -2}, ValueError, "finite"),
        ({"start": True, "from_log_std": -1, "final_log_std": -2}, TypeError, "a number"),
        ({"start": 0.5, "from_log_std": -1}, ValueError, r"missing \['final_log_std'\]"),
        ({"start": 0.5, "from_log_std": -1, "final_log_std": -2, "x": 1}, ValueError, "unknown"),
        (0.5, TypeError, "must be a mapping"),
    ],
)
def test_bad_schedules_are_clear_errors(value, error, match):
    with pytest.raises(error, match=match):
        ExplorationSchedule.from_hyperparam(value)


class _Record(BaseCallback):
    """The log std at each rollout's start (after the annealing callback) and at the end."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[tuple[int, float]] = []

    def _on_rollout_start(self) -> None:
        self.seen.append((self.model.num_timesteps, float(self.model.policy.log_std.detach()[0])))

    def _on_step(self) -> bool:
        return True


def test_ppo_learns_the_log_std_before_the_start_and_follows_the_schedule_after():
    """8 rollouts of 4 x 16 env-steps, start at half: the log std moves by learning in the
    first half (the check is not of a frozen parameter), equals the schedule at
    num_timesteps / total at every later rollout start, and stays at the last value
    through the last update (it is no longer learned)."""
    venv = PendubotSB3VecEnv(4, episode_duration=0.2, **V2_REWARD)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=4, learning_rate=3e-2,
                seed=0, device="cpu", policy_kwargs={"net_arch": [8]})  # fmt: skip
    schedule = ExplorationSchedule(start=0.5, from_log_std=-1.5, final_log_std=-3.5)
    rec = _Record()
    total = 8 * 64
    model.learn(total, callback=[ExplorationAnneal(schedule), rec])
    before = [v for k, v in rec.seen if k / total < 0.5]
    after = [(k, v) for k, v in rec.seen if k / total >= 0.5]
    assert len(before) == 4 and len(after) == 4
    assert len(set(before)) > 1  # learned: Adam moved it between rollouts
    for k, v in after:
        expected = -1.5 + (-3.5 + 1.5) * (k / total - 0.5) / 0.5
        assert v == pytest.approx(expected, abs=1e-6)  # float32 parameter
    assert float(model.policy.log_std[0]) == after[-1][1]
    assert not model.policy.log_std.requires_grad


def _opts(out, algo="ppo", **cfg):
    config = {"n_steps": 16, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"net_arch": [8]},
              "env_kwargs": {"episode_duration": 0.3},
              "exploration_anneal": {"start": 0.5, "from_log_std": -1.0, "final_log_std": -2.0},
              **cfg}  # fmt: skip
    config = {k: v for k, v in config.items() if v is not None}
    return TrainOptions(algo=algo, out=out, config=config, timesteps=256, n_envs=4,
                        eval_episodes=1, eval_freq=128, eval_duration=0.3,
                        progress_bar=False)  # fmt: skip


def test_pendubot_train_anneals_and_refuses_what_has_no_learned_log_std(tmp_path):
    res = train(_opts(tmp_path / "run"))
    from agents.policies.sb3_models import load_agent

    agent = load_agent("ppo", res.model_path)
    # 4 rollouts of 64 env-steps; the last starts at 192 of 256: progress 0.75
    np.testing.assert_allclose(float(agent.model.policy.log_std[0]), -1.5, atol=1e-6)
    with pytest.raises(UsageError, match="for ppo without use_sde"):
        train(_opts(tmp_path / "sde", use_sde=True))
    with pytest.raises(UsageError, match="for ppo without use_sde"):
        train(_opts(tmp_path / "sac", algo="sac", n_steps=None, n_epochs=None))
    with pytest.raises(UsageError, match="missing"):
        train(_opts(tmp_path / "bad", exploration_anneal={"start": 0.5}))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no file for a refused run
