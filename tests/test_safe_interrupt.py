"""Ctrl-C at a safe point: :class:`agents.outputs.SafePointInterrupt` records the signal and
raises it where the caller checks, and ``train`` stops at an env-step's end with its model
saved. Python raises ``KeyboardInterrupt`` wherever the main thread is when the signal
arrives; inside a numba kernel's call back into Python that became a ``SystemError`` that no
``except KeyboardInterrupt`` caught, and an interrupted training run lost its model."""

from __future__ import annotations

import signal

import pytest
from stable_baselines3.common.callbacks import BaseCallback

from agents.outputs import SafePointInterrupt, is_interrupt, signals_as_interrupt
from agents.policies.sb3_models import load_agent
from agents.rl.config import TrainOptions
from agents.rl.train import TrainingInterrupted, train


@pytest.fixture
def python_sigint():
    """SIGINT with Python's own handler, whatever the test runner set."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_a_signal_inside_the_block_waits_for_the_check(python_sigint):
    with SafePointInterrupt() as stop:
        signal.raise_signal(signal.SIGINT)  # would raise KeyboardInterrupt here
        assert stop.pending == "SIGINT"
        with pytest.raises(KeyboardInterrupt, match="SIGINT"):
            stop.check()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_second_signal_raises_at_once(python_sigint):
    with pytest.raises(KeyboardInterrupt), SafePointInterrupt():
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)
        pytest.fail("the second signal did not raise")


def test_a_signal_not_yet_checked_is_raised_when_the_block_ends(python_sigint):
    reached = []
    with pytest.raises(KeyboardInterrupt), SafePointInterrupt():
        signal.raise_signal(signal.SIGINT)
        reached.append(True)
    assert reached == [True]


def test_no_signal_no_interrupt(python_sigint):
    with SafePointInterrupt() as stop:
        stop.check()
    assert stop.pending is None


def test_sigterm_is_deferred_only_where_it_raises_the_interrupt(python_sigint):
    previous = signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        with SafePointInterrupt():  # SIGTERM's default (kill) is not ours to change
            assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
        with signals_as_interrupt(), SafePointInterrupt() as stop:
            signal.raise_signal(signal.SIGTERM)
            assert stop.pending == "SIGTERM"
            stop.pending = None
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_handler_of_the_users_is_left_alone(python_sigint):
    seen = []
    signal.signal(signal.SIGINT, lambda signum, frame: seen.append(signum))
    with SafePointInterrupt() as stop:
        signal.raise_signal(signal.SIGINT)
    assert seen == [signal.SIGINT] and stop.pending is None


def test_is_interrupt_sees_through_numbas_system_error():
    def numba_like(cause: BaseException) -> SystemError:
        try:
            raise SystemError("CPUDispatcher(...) returned a result with an exception set")
        except SystemError as exc:
            exc.__cause__ = cause
            return exc

    assert is_interrupt(KeyboardInterrupt())
    assert is_interrupt(numba_like(KeyboardInterrupt()))
    assert not is_interrupt(numba_like(ValueError()))
    assert not is_interrupt(SystemError("no cause"))
    assert not is_interrupt(ValueError())
    assert not is_interrupt(None)


class SignalAt(BaseCallback):
    """Sends SIGINT to the process at the first step at or after ``step`` env-steps, and
    records whether the call returned (it would not if the interrupt were raised there)."""

    def __init__(self, step: int) -> None:
        super().__init__()
        self.step, self.sent_at, self.returned = step, None, False

    def _on_step(self) -> bool:
        if self.sent_at is None and self.num_timesteps >= self.step:
            self.sent_at = self.num_timesteps
            signal.raise_signal(signal.SIGINT)
            self.returned = True
        return True


def test_train_stops_at_the_next_env_step_with_its_model(tmp_path, python_sigint):
    cfg = {
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 1,
        "policy_kwargs": {"net_arch": [8, 8]},
        "env_kwargs": {"episode_duration": 0.5},
    }
    opts = TrainOptions(
        algo="ppo",
        out=tmp_path / "run",
        config=cfg,
        timesteps=4096,
        n_envs=2,
        eval_episodes=1,
        eval_freq=128,
        eval_duration=0.5,
        progress_bar=False,
    )
    sender = SignalAt(300)
    with pytest.raises(TrainingInterrupted) as exc:
        train(opts, callbacks=[sender])
    assert sender.returned  # the signal was recorded, not raised inside the step
    # raised by the next step's first callback: one vector step (2 env-steps) later
    assert exc.value.result.rl_env_steps == sender.sent_at + 2
    agent = load_agent("ppo", tmp_path / "run" / "model.zip")
    assert agent.metadata["extra"]["rl_env_steps"] == sender.sent_at + 2
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
