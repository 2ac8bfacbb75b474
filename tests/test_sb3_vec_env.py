"""The SB3 VecEnv over the batched core against DummyVecEnv over the single env."""

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from agents.rl.vec_env import PendubotSB3VecEnv
from pendubot_env.env import PendubotTrackEnv

N = 4


def test_identical_to_dummy_vec_env_for_the_same_seeds_and_actions():
    kw = {"episode_duration": 0.3}  # truncations too, not only terminations
    ours = PendubotSB3VecEnv(N, full_info=True, **kw)
    ref = DummyVecEnv([lambda: PendubotTrackEnv(**kw) for _ in range(N)])
    ours.seed(21)
    ref.seed(21)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(0)
    n_done = n_trunc = 0
    for t in range(200):
        a = rng.uniform(-1.2, 1.2, (N, 1)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        for u, v in ((o1, o2), (r1, r2), (d1, d2)):
            assert u.dtype == v.dtype
            np.testing.assert_allclose(u, v, rtol=0, atol=1e-12, err_msg=str(t))
        for x, y in zip(i1, i2, strict=True):
            assert set(x) == set(y)
            for key in y:
                np.testing.assert_equal(x[key], y[key])
        n_done += int(d1.sum())
        n_trunc += sum(x["TimeLimit.truncated"] for x in i1)
    assert n_done >= 10 and n_trunc >= 1


def test_episode_info_only_at_episode_ends():
    """``episode_info``: the single env's info keys at the rows that end (for VecMonitor),
    the same values as ``full_info`` gives there, and nothing more elsewhere."""
    kw = {"episode_duration": 0.3}
    full = PendubotSB3VecEnv(N, full_info=True, **kw)
    ends = PendubotSB3VecEnv(N, episode_info=True, **kw)
    full.seed(3)
    ends.seed(3)
    full.reset()
    ends.reset()
    rng = np.random.default_rng(1)
    n_done = 0
    for _ in range(100):
        a = rng.uniform(-1.2, 1.2, (N, 1)).astype(np.float32)
        _, _, d1, i1 = full.step(a)
        _, _, d2, i2 = ends.step(a)
        np.testing.assert_array_equal(d1, d2)
        for done, x, y in zip(d2, i1, i2, strict=True):
            if done:
                assert set(x) == set(y)
                for key in x:
                    np.testing.assert_equal(x[key], y[key])
                n_done += 1
            else:
                assert set(y) == {"TimeLimit.truncated"}
    assert n_done >= 5


def test_vec_env_invariants():
    env = PendubotSB3VecEnv(3)
    obs = env.reset()
    assert obs.shape == (3, 6) and obs.dtype == np.float32
    assert env.observation_space.contains(obs[0])
    obs, rew, done, infos = env.step(np.ones((3, 1), np.float32))
    assert rew.shape == (3,) and done.shape == (3,) and len(infos) == 3
    assert all("TimeLimit.truncated" in i for i in infos)
    assert (
        env.get_attr("dt") == [0.01] * 3
        and env.env_method("_action_value", np.zeros(1)) == [0.0] * 3
    )
    assert env.env_is_wrapped(object) == [False] * 3
    with pytest.raises(ValueError, match="actions"):
        env.step(np.full((3, 1), np.nan))
    with pytest.raises(AttributeError):
        env.set_attr("dt", 0.02)


def test_ppo_learns_on_it_and_vec_normalize_wraps_it():
    env = VecNormalize(PendubotSB3VecEnv(4))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    obs = env.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 1)
