"""``pendubot sweep`` and what it rests on: resumable training (``pendubot train --resume``),
the grid of jobs on Dask, the report's statistics.

The training budgets are a few hundred env-steps: these tests check the plumbing, never
learning."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from stable_baselines3.common.callbacks import BaseCallback

from agents.rl.train import TrainingInterrupted, TrainOptions, train

TINY = {
    "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "n_envs": 2,
            "learning_rate": "lin_0.001", "policy_kwargs": {"net_arch": [8, 8]},
            "env_kwargs": {"episode_duration": 0.5}},
    "td3": {"learning_starts": 50, "buffer_size": 1000, "batch_size": 32, "gradient_steps": 1,
            "learning_rate": "lin_0.001", "policy_kwargs": {"net_arch": [8, 8]},
            "env_kwargs": {"episode_duration": 0.5}},
}  # fmt: skip
RUN = {"timesteps": 512, "eval_episodes": 1, "eval_freq": 128, "eval_duration": 0.5,
       "progress_bar": False}  # fmt: skip


class InterruptAt(BaseCallback):
    """Ctrl-C at the first step at or after ``steps`` env-steps."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.steps:
            raise KeyboardInterrupt
        return True


class Watch(BaseCallback):
    """The step count at the start and the learning rate the optimiser has at the end."""

    def _on_training_start(self) -> None:
        self.start = int(self.model.num_timesteps)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self.lr = float(self.model.policy.optimizer.param_groups[0]["lr"]) if hasattr(
            self.model.policy, "optimizer") else float(
            self.model.actor.optimizer.param_groups[0]["lr"])  # fmt: skip


def _opts(out: Path, algo: str, **kw) -> TrainOptions:
    return TrainOptions(algo=algo, out=out, config=TINY[algo], **{**RUN, **kw})


@pytest.mark.parametrize("algo", ["ppo", "td3"])
def test_an_interrupted_run_resumes_its_step_count_and_schedule(tmp_path, algo):
    full_watch = Watch()
    full = train(_opts(tmp_path / "full", algo), callbacks=[full_watch])
    with pytest.raises(TrainingInterrupted) as exc:
        train(_opts(tmp_path / "cut", algo), callbacks=[InterruptAt(300)])
    assert exc.value.result.rl_env_steps >= 300
    latest = json.loads((tmp_path / "cut" / "checkpoint" / "latest.json").read_text())
    saved = latest["state"]["rl_env_steps"]
    # saved at the start of the rollout the interrupt cut short: whole rollouts only
    assert 0 < saved <= 300 and saved % (128 if algo == "ppo" else 8) == 0
    watch = Watch()
    res = train(_opts(tmp_path / "cut", algo, resume=True), callbacks=[watch])
    assert watch.start == saved  # the step count goes on
    assert res.rl_env_steps == full.rl_env_steps == 512  # ... to the same total
    # the learning-rate schedule goes on too: its last value is the uninterrupted run's
    # (a schedule started afresh for the remaining steps would end elsewhere)
    assert watch.lr == pytest.approx(full_watch.lr)
    steps = [r["timesteps"] for r in res.eval_curve]
    assert steps == sorted(steps) and steps[0] == 0  # one curve, the evaluations before kept
    assert not (tmp_path / "cut" / "checkpoint").exists()  # a complete run keeps none
    names = json.loads((tmp_path / "cut" / "run_manifest.json").read_text())["files"]
    assert "checkpoint" not in names and "model.zip" in names


def test_resume_restores_the_replay_buffer_and_the_normalisation(tmp_path):
    cfg = {**TINY["td3"], "normalize": True}
    opts = TrainOptions(algo="td3", out=tmp_path / "r", config=cfg, **RUN)
    with pytest.raises(TrainingInterrupted):
        train(opts, callbacks=[InterruptAt(200)])
    latest = json.loads((tmp_path / "r" / "checkpoint" / "latest.json").read_text())
    saved = latest["state"]["rl_env_steps"]
    seen = {}

    class Look(BaseCallback):
        def _on_training_start(self) -> None:
            seen["pos"] = self.model.replay_buffer.pos
            seen["count"] = float(self.model.get_vec_normalize_env().obs_rms.count)

        def _on_step(self) -> bool:
            return True

    train(TrainOptions(algo="td3", out=tmp_path / "r", config=cfg, **RUN, resume=True),
          callbacks=[Look()])  # fmt: skip
    assert seen["pos"] == saved == 192  # the transitions up to the checkpoint, one env
    assert seen["count"] > 150  # the statistics of those steps, not a fresh start


def test_resume_of_a_complete_run_is_refused(tmp_path):
    from agents.cli import main

    train(_opts(tmp_path / "done", "ppo", timesteps=128))
    code = main(["train", "--algo", "ppo", "--out", str(tmp_path / "done"), "--resume"])
    assert code == 2
