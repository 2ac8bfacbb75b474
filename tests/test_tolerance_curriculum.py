"""A reward that changes mid-run: ``set_reward`` on the env, the batched SB3 envs and the
batch, and the ``tolerance_curriculum`` hyperparameter that narrows the tracking kernel.

The reference for a changed reward is an env built with the new settings from the start: from
the same seed and actions it has the same states (the reward does not act on the dynamics), so
from the change on the two must give the same rewards, bit for bit, and before it the changed
env must give the old ones."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv
from tiny_runs import RUN, TINY
from training_callbacks import InterruptAt

from agents.outputs import UsageError
from agents.rl.config import TrainOptions
from agents.rl.curriculum import ToleranceCurriculum, ToleranceSchedule, reward_env
from agents.rl.randomized_vec_env import RandomizedSB3VecEnv
from agents.rl.train import TrainingInterrupted, train
from agents.rl.vec_env import PendubotSB3VecEnv
from pendubot_env import ENV_ID_V2, ENV_KWARGS
from pendubot_env.batch import PendubotBatch
from pendubot_env.config import REWARD_FIELDS, V1_REWARD, V2_REWARD, TaskConfig
from pendubot_env.env import PendubotTrackEnv

V2 = {**ENV_KWARGS[ENV_ID_V2], "episode_duration": 1.0}  # 100 steps: resets inside the runs
SWITCH = 40  # the step before which the reward changes
STEPS = 150

#: For each reward field, a valid value other than v2's (each changes the reward of a step
#: near upright with a nonzero torque and tracking error)
OTHER = {
    "tracking_scale": 0.02,
    "torque_weight": 0.5,
    "tracking_weight": 2.0,
    "tracking_wide_scale": 0.1,
    "tracking_wide_weight": 1.0,
    "posture_scale": 0.1,
    "posture_weight": 1.0,
    "posture_gate": False,
}


def _actions(n_envs: int, seed: int = 0) -> list[np.ndarray]:
    """Small random torques (a fifth of the limit): episodes that track badly and fall late."""
    rng = np.random.default_rng(seed)
    return [rng.uniform(-0.2, 0.2, (n_envs, 1)).astype(np.float32) for _ in range(STEPS)]


def _single_run(env: PendubotTrackEnv, change: dict[str, Any] | None) -> list[tuple[Any, ...]]:
    """``(obs, reward, terminated, truncated)`` of every step from seed 7, resetting at an
    episode's end, with ``change`` applied before step :data:`SWITCH`."""
    out: list[tuple[Any, ...]] = []
    env.reset(seed=7)
    for k, a in enumerate(_actions(1)):
        if k == SWITCH and change:
            env.set_reward(**change)
        obs, r, term, trunc, _ = env.step(a[0])
        out.append((obs, r, term, trunc))
        if term or trunc:
            env.reset()
    return out


def _assert_same_dynamics(a: list[tuple[Any, ...]], b: list[tuple[Any, ...]]) -> None:
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[2:] == y[2:]


def test_reward_fields_are_the_reward_settings_of_every_version():
    assert set(V1_REWARD) | set(V2_REWARD) <= set(REWARD_FIELDS) == set(OTHER)
    assert set(REWARD_FIELDS) <= {f for f in TaskConfig.__dataclass_fields__}


@pytest.mark.parametrize("name", REWARD_FIELDS)
def test_a_reward_field_changed_mid_episode_changes_the_rewards_from_then_on_only(name):
    """Observations and episode ends as the untouched env's throughout; the rewards the old
    env's before the change and the fresh env's (built with the new value) after it, and
    not the old env's there (so the change reached the compiled step)."""
    change = {name: OTHER[name]}
    old = _single_run(PendubotTrackEnv(**V2), None)
    changed_env = PendubotTrackEnv(**V2)
    changed = _single_run(changed_env, change)
    fresh = _single_run(PendubotTrackEnv(**{**V2, **change}), None)
    _assert_same_dynamics(changed, old)
    _assert_same_dynamics(changed, fresh)
    assert [s[1] for s in changed[:SWITCH]] == [s[1] for s in old[:SWITCH]]
    assert [s[1] for s in changed[SWITCH:]] == [s[1] for s in fresh[SWITCH:]]
    assert [s[1] for s in changed[SWITCH:]] != [s[1] for s in old[SWITCH:]]
    assert getattr(changed_env.config, name) == OTHER[name]


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        ({"dt": 0.02}, ValueError, r"only the reward's fields .* got \['dt'\]"),
        ({"tracking_scale": 0.05, "q2_bound": 1.0}, ValueError, r"got \['q2_bound'\]"),
        ({"tracking_scale": 0.0}, ValueError, "tracking_scale must be finite and > 0, got 0.0"),
        ({"tracking_scale": float("nan")}, ValueError, "tracking_scale"),
        ({"posture_gate": 1}, TypeError, "posture_gate must be a bool"),
    ],
)
def test_a_bad_change_is_a_one_line_error_and_changes_nothing(change, error, message):
    env = PendubotTrackEnv(**V2)
    before = env.config
    with pytest.raises(error, match=message) as exc:
        env.set_reward(**change)
    assert len(str(exc.value).splitlines()) == 1
    assert env.config is before
    got, want = _single_run(env, None), _single_run(PendubotTrackEnv(**V2), None)
    _assert_same_dynamics(got, want)
    assert [s[1] for s in got] == [s[1] for s in want]


def test_a_batch_refuses_a_config_that_changes_more_than_the_reward():
    env = PendubotTrackEnv(**V2)
    batch = PendubotBatch(2, env.config, env.params, env.exo)
    with pytest.raises(ValueError, match=r"\['dt', 'episode_duration'\] differ"):
        batch.set_config(env.config.replace(dt=0.02, episode_duration=2.0))
    with pytest.raises(TypeError, match="must be a TaskConfig"):
        batch.set_config({"tracking_scale": 0.02})  # type: ignore[arg-type]
    assert batch.config is env.config


def _vec_run(venv: Any, change: dict[str, Any] | None) -> list[tuple[Any, ...]]:
    """``(obs, rewards, dones)`` of every step of an SB3 ``VecEnv`` from seed 3 (its own
    autoreset), with ``change`` applied before step :data:`SWITCH`."""
    venv.seed(3)
    venv.reset()
    out: list[tuple[Any, ...]] = []
    for k, a in enumerate(_actions(venv.num_envs, seed=1)):
        if k == SWITCH and change:
            venv.set_reward(**change)
        obs, r, d, _ = venv.step(a)
        out.append((obs.copy(), r.copy(), d.copy()))
    return out


def _check_vec(make: Any) -> None:
    change = {"tracking_scale": 0.02}
    old, changed_env = _vec_run(make(V2), None), make(V2)
    changed, fresh = _vec_run(changed_env, change), _vec_run(make({**V2, **change}), None)
    for k, (x, y, z) in enumerate(zip(changed, old, fresh, strict=True)):
        np.testing.assert_array_equal(x[0], y[0])
        np.testing.assert_array_equal(x[2], y[2])
        np.testing.assert_array_equal(x[1], (y if k < SWITCH else z)[1])
    assert any(not np.array_equal(x[1], y[1]) for x, y in zip(changed, old, strict=True))
    assert changed_env.get_attr("config")[0].tracking_scale == 0.02


def test_the_batched_sb3_env_changes_every_sub_envs_reward():
    _check_vec(lambda kw: PendubotSB3VecEnv(4, **kw))


def test_the_randomised_env_changes_every_groups_reward_and_keeps_its_draws():
    """Two groups, plants and references drawn per block: the draws come from the sampler's
    own generator, which the change does not touch, so the tasks are the untouched env's."""
    dr = {
        "n_groups": 2,
        "scale_ranges": {"m2": (0.8, 1.2)},
        "alpha": (0.2, 0.5),
        "amplitude": (0.5, 1.0),
    }
    _check_vec(lambda kw: RandomizedSB3VecEnv(4, **dr, **kw))


def test_the_gymnasium_vector_env_changes_every_sub_envs_reward():
    """``PendubotTrackVectorEnv`` (next-step autoreset) against one built with the new
    scale, from the same seed and actions; the same call through ``gymnasium.make_vec``'s
    ``unwrapped``."""
    import gymnasium as gym

    from pendubot_env.vector import PendubotTrackVectorEnv

    def run(venv: Any, change: dict[str, Any] | None) -> list[tuple[Any, ...]]:
        venv.reset(seed=5)
        out = []
        for k, a in enumerate(_actions(venv.num_envs, seed=2)):
            if k == SWITCH and change:
                venv.set_reward(**change)
            obs, r, term, trunc, _ = venv.step(a)
            out.append((obs.copy(), r.copy(), term.copy(), trunc.copy()))
        return out

    change = {"tracking_scale": 0.02}
    old = run(PendubotTrackVectorEnv(3, **V2), None)
    changed = run(PendubotTrackVectorEnv(3, **V2), change)
    fresh = run(PendubotTrackVectorEnv(3, **{**V2, **change}), None)
    for k, (x, y, z) in enumerate(zip(changed, old, fresh, strict=True)):
        for i in (0, 2, 3):
            np.testing.assert_array_equal(x[i], y[i])
        np.testing.assert_array_equal(x[1], (y if k < SWITCH else z)[1])
    assert any(not np.array_equal(x[1], y[1]) for x, y in zip(changed, old, strict=True))
    made = gym.make_vec(ENV_ID_V2, num_envs=3, vectorization_mode="vector_entry_point")
    made.unwrapped.set_reward(tracking_scale=0.02)
    assert made.unwrapped.config.tracking_scale == 0.02
    with pytest.raises(ValueError, match=r"got \['dt'\]"):
        made.unwrapped.set_reward(dt=0.02)


# ------------------------------------------------------------------------- the hyperparameter
def test_the_schedule_is_linear_from_its_start_to_the_end():
    s = ToleranceSchedule(start=0.5, from_tracking_scale=0.1, final_tracking_scale=0.02)
    assert s.scale_at(0.0) is None and s.scale_at(0.4999) is None
    assert s.scale_at(0.5) == 0.1
    assert s.scale_at(0.75) == pytest.approx(0.06, abs=1e-15)
    assert s.scale_at(1.0) == 0.02
    given = {"start": 0.5, "from_tracking_scale": 0.1, "final_tracking_scale": 0.02}
    assert ToleranceSchedule.from_hyperparam(given) == s
    assert ToleranceSchedule.from_hyperparam(None) is None


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        ({"start": 0.5, "from_tracking_scale": 0.1, "final_tracking_scale": 0.0}, ValueError,
         r"final_tracking_scale must be > 0 rad, got 0.0"),
        ({"start": 0.5, "from_tracking_scale": -0.1, "final_tracking_scale": 0.01}, ValueError,
         "from_tracking_scale must be > 0"),
        ({"start": 1.0, "from_tracking_scale": 0.1, "final_tracking_scale": 0.01}, ValueError,
         r"\[0, 1\)"),
        ({"start": 0.5, "from_tracking_scale": "wide", "final_tracking_scale": 0.01}, TypeError,
         "a number"),
        ({"start": 0.5, "final_tracking_scale": 0.01}, ValueError,
         r"missing \['from_tracking_scale'\]"),
        (0.03, TypeError, "must be a mapping"),
    ],
)  # fmt: skip
def test_bad_schedules_are_one_line_errors(value, error, match):
    with pytest.raises(error, match=match) as exc:
        ToleranceSchedule.from_hyperparam(value)
    assert len(str(exc.value).splitlines()) == 1


def test_the_callback_needs_a_batched_env_under_the_wrappers():
    venv = DummyVecEnv([lambda: PendubotTrackEnv(**V2)])
    with pytest.raises(ValueError, match="needs a batched PendubotTrack training env"):
        reward_env(venv)
    schedule = ToleranceSchedule(start=0.0, from_tracking_scale=0.1, final_tracking_scale=0.05)
    model = SAC("MlpPolicy", venv, learning_starts=8, device="cpu", seed=0)
    with pytest.raises(ValueError, match="set_reward"):
        model.learn(16, callback=ToleranceCurriculum(schedule))


SCHEDULE = {"start": 0.5, "from_tracking_scale": 0.1, "final_tracking_scale": 0.02}


class Scales(BaseCallback):
    """The training env's tracking scale in force at every env-step, by step count, read from
    the batched env under the wrappers independently of :class:`ToleranceCurriculum`."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: dict[int, float] = {}
        self.chain: list[str] = []  # the training env's wrappers, outermost first

    def _init_callback(self) -> None:
        env: Any = self.training_env
        while env is not None:
            self.chain.append(type(env).__name__)
            env = getattr(env, "venv", None)

    def _on_step(self) -> bool:
        base = reward_env(self.training_env)
        self.seen[int(self.num_timesteps)] = base.template.config.tracking_scale
        return True


def _opts(out: Path, extra: dict[str, Any] | None = None, **kw: Any) -> TrainOptions:
    cfg = {**TINY["td3"], "tolerance_curriculum": SCHEDULE, **(extra or {})}
    return TrainOptions(algo="td3", out=out, config=cfg, **{**RUN, **kw})


def _expected(step: int) -> float:
    """The scale during env-step ``step`` of 512: the run's own 0.1 (v2's) before half-way,
    then the schedule at the start of the step's rollout (one env, 8 steps per rollout: the
    rollout of step s starts at 8 * ((s - 1) // 8))."""
    start = 8 * ((step - 1) // 8)
    if start < 256:
        return 0.1
    return 0.1 + (0.02 - 0.1) * (start / 512 - 0.5) / 0.5


def test_pendubot_train_narrows_the_kernel_at_each_rollout_from_the_start(tmp_path):
    scales = Scales()
    train(_opts(tmp_path / "r"), callbacks=[scales])
    assert sorted(scales.seen) == list(range(1, 513))
    for step, value in scales.seen.items():
        assert value == pytest.approx(_expected(step), rel=1e-12), step
    assert scales.seen[512] == pytest.approx(0.0225, rel=1e-12)  # the rollout of 504..512


def test_the_kernel_narrows_under_the_normalisation_and_the_integral_wrapper(tmp_path):
    """The variants' stack: ``VecNormalize`` over the monitor over the error integral's
    ``VecEnvWrapper``, over the batched env whose reward changes."""
    extra = {
        "normalize": {"norm_obs": True, "norm_reward": False},
        "env_wrapper": ["agents.policies.integral_obs.ErrorIntegralObservation"],
    }
    scales = Scales()
    train(_opts(tmp_path / "r", extra), callbacks=[scales])
    assert scales.chain == ["VecNormalize", "VecMonitor", "VecErrorIntegral", "PendubotSB3VecEnv"]
    assert sorted(scales.seen) == list(range(1, 513))
    for step, value in scales.seen.items():
        assert value == pytest.approx(_expected(step), rel=1e-12), step


def test_a_resumed_run_narrows_the_kernel_as_an_uninterrupted_one(tmp_path):
    """Interrupted at env-step 300 (checkpoint at 296): the resumed run's first rollout starts
    at 296 and gets the schedule's value there, not the run's own 0.1."""
    out = tmp_path / "r"
    with pytest.raises(TrainingInterrupted):
        train(_opts(out), callbacks=[InterruptAt(300)])
    scales = Scales()
    train(_opts(out, resume=True), callbacks=[scales])
    assert sorted(scales.seen) == list(range(297, 513))
    for step, value in scales.seen.items():
        assert value == pytest.approx(_expected(step), rel=1e-12), step


def test_pendubot_train_refuses_a_bad_curriculum_before_any_file(tmp_path):
    bad = {**SCHEDULE, "final_tracking_scale": -0.01}
    with pytest.raises(UsageError, match="final_tracking_scale must be > 0"):
        train(TrainOptions(algo="td3", out=tmp_path / "bad",
                           config={**TINY["td3"], "tolerance_curriculum": bad}, **RUN))  # fmt: skip
    assert not (tmp_path / "bad").exists()
