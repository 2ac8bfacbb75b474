"""Helpers of the observation-wrapper tests (a helper module, not a test file): the training
pipeline of an observation history with frozen normalisation statistics, which the history
tests compare ``ObservationHistory.inputs`` against, and a lockstep run of a wrapper's single
and vector forms."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecFrameStack, VecNormalize

from agents.policies.obs_history import ObservationHistory
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.wrappers import ReferenceVariation


def frozen_pipeline(
    h: ObservationHistory, base: VecEnv, inner_type: type, rng: np.random.Generator
) -> tuple[Any, VecNormalize, int]:
    """``base -> h.wrap_inner -> VecNormalize (frozen) -> [VecFrameStack]``, as ``pendubot
    train`` builds it, with non-trivial statistics drawn from ``rng`` (means N(0, 0.3),
    variances U(0.01, 2)); the outermost env, the normalisation and one frame's size. The
    innermost wrapper must be ``inner_type``."""
    inner = h.wrap_inner(base)
    assert isinstance(inner, inner_type)
    vn = VecNormalize(inner, norm_reward=False, training=False)
    d = h.frame_dim(6)
    vn.obs_rms.mean = rng.normal(0.0, 0.3, d)
    vn.obs_rms.var = rng.uniform(0.01, 2.0, d)
    venv = VecFrameStack(vn, h.frame_stack) if h.frame_stack > 1 else vn
    return venv, vn, d


def assert_inputs_follow(
    h: ObservationHistory,
    venv: Any,
    vn: VecNormalize,
    rng: np.random.Generator,
    steps: int,
    alpha: Any = lambda: None,
) -> tuple[int, Any, np.ndarray]:
    """Reset ``venv`` and step it ``steps`` times with random actions from ``rng``, asserting
    at every step that :meth:`ObservationHistory.inputs`, fed the raw observations, the dones
    and ``alpha()`` (each row's reference frequency, for a history that appends it), equals
    the pipeline's observation bit for bit. Returns the episode ends seen, the last state
    and the last raw observations."""
    n = venv.num_envs
    obs = venv.reset()
    raw = vn.get_original_obs()[:, :6]
    x, state = h.inputs(raw, None, None, vn.normalize_obs, alpha())
    np.testing.assert_array_equal(x, obs)
    assert x.shape == (n, h.frame_stack * h.frame_dim(6))
    ends = 0
    for _ in range(steps):
        obs, _, dones, _ = venv.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32))
        raw = vn.get_original_obs()[:, :6]
        x, state = h.inputs(raw, state, dones, vn.normalize_obs, alpha())
        np.testing.assert_array_equal(x, obs)
        ends += int(np.sum(dones))
    return ends, state, raw


def assert_lockstep(single: VecEnv, vec: VecEnv, rng: np.random.Generator, steps: int) -> list[Any]:
    """Reset two VecEnvs of the same task (seeded by the caller) and step them ``steps`` times
    with the same random actions from ``rng``, asserting that observations, rewards, dones and
    the done rows' terminal observations agree bit for bit. Returns ``vec``'s ``(obs, dones,
    infos)`` of each step, for the caller's own checks."""
    np.testing.assert_array_equal(single.reset(), vec.reset())
    seen = []
    for _ in range(steps):
        a = rng.uniform(-1, 1, (single.num_envs, 1)).astype(np.float32)
        o1, r1, d1, i1 = single.step(a)
        o2, r2, d2, i2 = vec.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for i in np.flatnonzero(d1):
            np.testing.assert_array_equal(
                i1[i]["terminal_observation"], i2[i]["terminal_observation"]
            )
        seen.append((o2, d2, i2))
    return seen


def varying_reference_pair(
    wrapper: Any, vec_wrapper: Any, n: int, alphas: tuple[float, float], **env_kwargs: Any
) -> tuple[VecEnv, VecEnv]:
    """A wrapper's single and vector forms over ``n`` envs whose every reset draws the
    reference frequency from ``alphas`` (``ReferenceVariation``): a ``DummyVecEnv`` of
    ``wrapper(env)`` and ``vec_wrapper(DummyVecEnv(env))``, the vector form reading the
    sub-envs' frequencies through ``get_attr``. Not seeded (the caller seeds both alike)."""

    def make(wrap: bool) -> Any:
        def thunk() -> Any:
            e = ReferenceVariation(PendubotTrackEnv(**env_kwargs), alpha=alphas)
            return wrapper(e) if wrap else e

        return thunk

    single = DummyVecEnv([make(True) for _ in range(n)])
    return single, vec_wrapper(DummyVecEnv([make(False) for _ in range(n)]))


def train_tiny_ppo(out: Any, env_wrapper: Any) -> Any:
    """``pendubot train``'s result for a 256-env-step PPO run into ``out`` whose observation
    goes through ``env_wrapper`` (a Zoo value): an 8x8 network on 0.5-s episodes, enough to
    write a model whose loading and inputs the caller checks, not to learn."""
    from agents.rl.config import TrainOptions
    from agents.rl.train import train

    tiny = {"n_steps": 32, "batch_size": 64, "n_epochs": 1,
            "policy_kwargs": {"net_arch": [8, 8]}, "env_kwargs": {"episode_duration": 0.5},
            "env_wrapper": env_wrapper}  # fmt: skip
    opts = TrainOptions(algo="ppo", out=out, config=tiny, timesteps=256, n_envs=4,
                        eval_episodes=2, eval_freq=128, eval_duration=0.5,
                        progress_bar=False)  # fmt: skip
    return train(opts)
