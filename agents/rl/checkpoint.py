"""Resumable training: the checkpoint of a ``pendubot train`` run and how it is restored.

A run directory holds, while the run is under way, ``checkpoint/``:

========================  ==================================================================
``latest.json``           which generation is current, and the run's state at that point:
                          RL env-steps, expert env-steps, training wall time so far, the
                          evaluation curve, the best evaluation's score
``gN/model.sb3``          the SB3 model as ``model.save`` writes it (a zip without the
                          ``pendubot.json`` of a run's models, so not named like them): the
                          networks, their optimisers, ``num_timesteps``, the schedules
``gN/replay_buffer.pkl``  off-policy algorithms: the replay buffer (SB3's
                          ``save_replay_buffer``)
``gN/vecnormalize.pkl``   the ``VecNormalize`` statistics (if the run normalises), and
                          whether they were still being updated (``training``)
``gN/arrays.npz``         the arrays of the run's stateful callbacks (``weight_average``'s
                          running mean, :mod:`agents.rl.weight_average`), if it has any
========================  ==================================================================

A generation ``gN`` (``N`` the RL env-steps) is written in full before ``latest.json`` names it
(atomically), and only then are the older generations removed: an interruption at any moment
leaves the previous generation or the new one, never a mix.

:class:`ResumeCheckpoint` writes one at the first rollout boundary after every ``every``
env-steps (where the model, its optimiser and the replay buffer agree: the previous update
is done and no transition of the next rollout is collected yet), and
:meth:`ResumeCheckpoint.interrupted` one when the run is cut short (Ctrl-C, SIGTERM). A run cut
short while collecting a rollout is saved as at that rollout's start: ``num_timesteps`` and,
off-policy, the replay buffer's position are those of the boundary, so that the transitions of the
partial rollout are discarded (PPO never trains on them anyway), the resumed run collects the
rollout again, and its step count ends where an uninterrupted run's does (whole rollouts of
``n_steps`` or ``train_freq``). Cut short in an update, it is saved as it is.

:func:`load_checkpoint` restores a model built for the same run (``pendubot train --resume``):
the learning continues with ``reset_num_timesteps=False``, so neither the step count nor the
schedules' progress start again. The random generators' states are not restored: a resumed
run is a continuation, not a bit-for-bit replay of the uninterrupted one.
"""

from __future__ import annotations

import json
import pickle
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from agents.outputs import UsageError, atomic_path, write_json

__all__ = [
    "CHECKPOINT_DIR",
    "ResumeCheckpoint",
    "ResumeState",
    "check_resumable",
    "load_checkpoint",
    "remove_checkpoint",
]

#: The checkpoint's directory inside a run directory.
CHECKPOINT_DIR = "checkpoint"
_LATEST = "latest.json"
_ARRAYS = "arrays.npz"


@dataclass(frozen=True)
class ResumeState:
    """The run's own state in a checkpoint (``latest.json``'s ``state``), which
    ``pendubot train --resume`` continues: the RL env-steps of the checkpoint, the expert
    env-steps, the training wall time and the BC wall time so far, the evaluation curve
    (``eval_curve.json``'s records), the step count of its latest evaluation, and the arrays
    of its stateful callbacks (``arrays.npz``; empty without)."""

    rl_env_steps: int
    expert_env_steps: int
    wall_time: float
    bc_wall_time: float
    curve: list[dict[str, Any]]
    last_eval: int
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, state: dict[str, Any]) -> ResumeState:
        """From ``latest.json``'s ``state`` (``KeyError``, ``TypeError``, ``ValueError`` if it
        is not one)."""
        return cls(
            rl_env_steps=int(state["rl_env_steps"]),
            expert_env_steps=int(state["expert_env_steps"]),
            wall_time=float(state["wall_time"]),
            bc_wall_time=float(state.get("bc_wall_time", 0.0)),
            curve=[dict(r) for r in state["curve"]],
            last_eval=int(state["last_eval"]),
        )


def _latest(run_dir: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((run_dir / CHECKPOINT_DIR / _LATEST).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and "generation" in data else None


def check_resumable(run_dir: Path) -> bool:
    """Whether ``run_dir`` has a checkpoint to resume from.

    Raises
    ------
    UsageError
        ``run_dir`` holds a complete run (its ``summary.json`` is not marked interrupted and
        there is no checkpoint): there is nothing to resume.
    """
    if _latest(run_dir) is not None:
        return True
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    if isinstance(summary, dict) and not summary.get("interrupted", False):
        raise UsageError(f"--out {run_dir} holds a complete run: there is nothing to resume")
    return False


def remove_checkpoint(run_dir: Path) -> None:
    """Remove ``run_dir``'s checkpoint (once the run is complete): ``latest.json`` first, so
    that a removal cut short leaves no checkpoint that names a removed generation."""
    (run_dir / CHECKPOINT_DIR / _LATEST).unlink(missing_ok=True)
    shutil.rmtree(run_dir / CHECKPOINT_DIR, ignore_errors=True)


def load_checkpoint(
    run_dir: Path, model: BaseAlgorithm, vec_normalize: VecNormalize | None
) -> tuple[BaseAlgorithm, ResumeState] | None:
    """The model of ``run_dir``'s checkpoint on ``model``'s env, and the run's saved state.

    ``model`` is the freshly built model of the same options (its env, device and
    TensorBoard folder are kept); the checkpoint's model replaces it with its weights,
    optimiser states, ``num_timesteps`` and schedules, its replay buffer is loaded, and
    ``vec_normalize`` gets the saved statistics, and the state's ``arrays`` are those of
    ``arrays.npz`` (read without pickles). Returns None without a checkpoint.
    """
    latest = _latest(run_dir)
    if latest is None:
        return None
    state = ResumeState.from_dict(latest["state"])
    gen = run_dir / CHECKPOINT_DIR / str(latest["generation"])
    env = model.get_env()
    assert env is not None
    loaded = type(model).load(
        gen / "model.sb3", env=env, device="cpu", tensorboard_log=model.tensorboard_log
    )
    if isinstance(loaded, OffPolicyAlgorithm) and (gen / "replay_buffer.pkl").is_file():
        loaded.load_replay_buffer(gen / "replay_buffer.pkl")
    if vec_normalize is not None and (gen / "vecnormalize.pkl").is_file():
        with open(gen / "vecnormalize.pkl", "rb") as fh:
            saved = pickle.load(fh)
        vec_normalize.obs_rms, vec_normalize.ret_rms = saved.obs_rms, saved.ret_rms
        # frozen statistics stay frozen: before the resumed run's first reset updates them
        vec_normalize.training = saved.training
    if (gen / _ARRAYS).is_file():
        with np.load(gen / _ARRAYS, allow_pickle=False) as npz:
            state = replace(state, arrays={k: npz[k] for k in npz.files})
    return loaded, state


class ResumeCheckpoint(BaseCallback):
    """Write the run's checkpoint every ``every`` env-steps (see the module docstring).

    Parameters
    ----------
    run_dir : Path
        The run directory (the checkpoint goes to ``run_dir/checkpoint``).
    every : int
        Env-steps between checkpoints (taken at the next rollout boundary).
    state : callable
        ``() -> dict``: the run's own state to save with the model (JSON data).
    vec_normalize : VecNormalize or None
    arrays : callable or None
        ``() -> dict of str to ndarray``: the arrays of the run's stateful callbacks, saved as
        ``arrays.npz`` (None: none).
    """

    def __init__(
        self,
        run_dir: Path,
        every: int,
        state: Callable[[], dict[str, Any]],
        vec_normalize: VecNormalize | None,
        arrays: Callable[[], dict[str, np.ndarray]] | None = None,
    ) -> None:
        super().__init__(verbose=0)
        self.run_dir = Path(run_dir)
        self.every = int(every)
        self.state = state
        self.arrays = arrays
        self.vec_normalize = vec_normalize
        self.last = -1
        self.boundary = 0
        self.in_rollout = False
        self.buffer_pos: tuple[int, bool] | None = None
        #: the generations written, with the wall time each took (for the benchmarks)
        self.written: list[tuple[int, float]] = []

    def _on_training_start(self) -> None:
        self.last = self.boundary = int(self.model.num_timesteps)

    def _on_rollout_start(self) -> None:
        self.boundary = int(self.model.num_timesteps)
        self.in_rollout = True
        rb = getattr(self.model, "replay_buffer", None)
        self.buffer_pos = None if rb is None else (int(rb.pos), bool(rb.full))
        if self.boundary - self.last >= self.every:
            self.write(self.boundary)

    def _on_rollout_end(self) -> None:
        self.in_rollout = False

    def _on_step(self) -> bool:
        return True

    def interrupted(self) -> None:
        """Checkpoint a run cut short (see the module docstring for the step count)."""
        if self.model is None:
            return
        if not self.in_rollout:
            steps, pos = int(self.model.num_timesteps), None
        else:
            steps, pos = self.boundary, self.buffer_pos
        if steps > self.last:
            self.write(steps, pos)

    def write(self, steps: int, buffer_pos: tuple[int, bool] | None = None) -> None:
        """Write generation ``g{steps}`` with ``num_timesteps = steps`` (and the replay
        buffer's ``(pos, full)`` at ``buffer_pos``), then point ``latest.json`` to it."""
        t = time.perf_counter()
        root = self.run_dir / CHECKPOINT_DIR
        gen = root / f"g{steps}"
        shutil.rmtree(gen, ignore_errors=True)
        gen.mkdir(parents=True)
        real = self.model.num_timesteps
        self.model.num_timesteps = steps
        try:
            with atomic_path(gen / "model.sb3") as tmp:
                self.model.save(tmp)
        finally:
            self.model.num_timesteps = real
        if isinstance(self.model, OffPolicyAlgorithm):
            _save_buffer(self.model, gen / "replay_buffer.pkl", buffer_pos)
        if self.vec_normalize is not None:
            with atomic_path(gen / "vecnormalize.pkl") as tmp:
                self.vec_normalize.save(str(tmp))
        if self.arrays is not None:
            arrays: dict[str, Any] = self.arrays()
            with atomic_path(gen / _ARRAYS) as tmp, open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        state = {**self.state(), "rl_env_steps": steps}
        write_json(root / _LATEST, {"generation": gen.name, "state": state}, indent=1)
        for old in root.iterdir():
            if old.is_dir() and old.name != gen.name:
                shutil.rmtree(old, ignore_errors=True)
        self.last = steps
        self.written.append((steps, time.perf_counter() - t))


def _save_buffer(model: OffPolicyAlgorithm, path: Path, pos: tuple[int, bool] | None) -> None:
    """``save_replay_buffer`` atomically, with the buffer's position set back to ``pos``."""
    rb = model.replay_buffer
    assert rb is not None
    real = (rb.pos, rb.full)
    if pos is not None:
        rb.pos, rb.full = pos
    try:
        with atomic_path(path) as tmp:
            model.save_replay_buffer(tmp)
    finally:
        rb.pos, rb.full = real
