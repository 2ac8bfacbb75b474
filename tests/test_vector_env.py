"""The batched PendubotTrack-v0 against Gymnasium's SyncVectorEnv over the single env."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pendubot_env  # noqa: F401
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.reference import TERMINATION_REASONS
from pendubot_env.vector import PendubotTrackVectorEnv

N = 6


def make_pair(n=N, **kwargs):
    vec = gym.make_vec(
        "PendubotTrack-v0", num_envs=n, vectorization_mode="vector_entry_point", **kwargs
    )
    sync = gym.make_vec("PendubotTrack-v0", num_envs=n, vectorization_mode="sync", **kwargs)
    return vec, sync


def assert_same_step(r1, r2, t):
    for name, u, v in zip(
        ("obs", "reward", "terminated", "truncated"), r1[:4], r2[:4], strict=True
    ):
        assert u.dtype == v.dtype and u.shape == v.shape, name
        np.testing.assert_allclose(u, v, rtol=0, atol=1e-12, err_msg=f"{name} at step {t}")
    i1, i2 = r1[-1], r2[-1]
    assert set(i1) == set(i2)
    for key in i2:
        assert i1[key].dtype == i2[key].dtype and i1[key].shape == i2[key].shape, key
        if i2[key].dtype == object:
            assert list(i1[key]) == list(i2[key]), (key, t)
        else:
            np.testing.assert_allclose(i1[key], i2[key], rtol=0, atol=1e-12, err_msg=key)


def test_make_vec_returns_the_batched_env_with_batched_spaces():
    env = gym.make_vec("PendubotTrack-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(env.unwrapped, PendubotTrackVectorEnv)
    single = PendubotTrackEnv()
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space.shape == (4, 6) and env.action_space.shape == (4, 1)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    "kwargs", [{}, {"dt": 0.02, "substeps": 2, "tau_max": 3.0, "exo": {"alpha": 0.5}}]
)
def test_equals_sync_vector_env_with_autoresets(kwargs):
    """Random actions (some outside the box) make episodes end often: autoresets included."""
    vec, sync = make_pair(**kwargs)
    o1, i1 = vec.reset(seed=11)
    o2, i2 = sync.reset(seed=11)
    assert_same_step(
        (o1, o1[:, 0], o1[:, 0], o1[:, 0], i1), (o2, o2[:, 0], o2[:, 0], o2[:, 0], i2), 0
    )
    rng = np.random.default_rng(0)
    dones = 0
    for t in range(300):
        a = rng.uniform(-1.3, 1.3, (N, 1)).astype(np.float32)
        r1, r2 = vec.step(a), sync.step(a)
        assert_same_step(r1, r2, t)
        dones += int(np.sum(r1[2] | r1[3]))
    assert dones >= 10  # the autoreset path was exercised


def test_truncation_and_next_step_autoreset_match_sync():
    kw = {"episode_duration": 0.05, "exo": {"amplitude": 0.01}}
    vec, sync = make_pair(**kw)
    state = {"state": (np.pi / 2, 0.0, 0.0, 0.0)}
    vec.reset(seed=0, options=state)
    sync.reset(seed=0, options=dict(state))
    a = np.zeros((N, 1), np.float32)
    truncs = []
    for t in range(12):
        r1, r2 = vec.step(a), sync.step(a)
        assert_same_step(r1, r2, t)
        truncs.append(bool(r1[3][0]))
    # truncated at step 5, reset (reward 0, time 0) at step 6, truncated again at step 11
    assert truncs == [False] * 4 + [True] + [False] * 5 + [True, False]


def test_env_i_follows_a_single_env_seeded_s_plus_i():
    vec = PendubotTrackVectorEnv(4)
    vec.reset(seed=100)
    singles = [PendubotTrackEnv() for _ in range(4)]
    for i, env in enumerate(singles):
        env.reset(seed=100 + i)
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-0.2, 0.2, (4, 1)).astype(np.float32)
        _, rew, term, trunc, info = vec.step(a)
        for i, env in enumerate(singles):
            _, r, te, tr, inf = env.step(a[i])
            np.testing.assert_allclose(info["state"][i], inf["state"], rtol=0, atol=1e-12)
            assert abs(rew[i] - r) <= 1e-12 and term[i] == te and trunc[i] == tr


def test_reset_options_batched_and_partial():
    vec, sync = make_pair(3)
    x = np.array([[1.3, 0.2, 0.0, 0.0], [1.5, -0.1, 0.1, 0.0], [1.6, 0.0, 0.0, 0.3]])
    w = np.array([[0.0, 1.0], [1.0, 0.0], [0.6, 0.8]])
    _, info = vec.reset(seed=0, options={"state": x, "exo_state": w})
    np.testing.assert_array_equal(info["state"], x)
    np.testing.assert_array_equal(info["exo_state"], w)
    vec.step(np.zeros((3, 1), np.float32))
    sync.reset(seed=0)
    vec.reset(seed=0)
    mask = np.array([False, True, False])
    o1, i1 = vec.reset(seed=5, options={"reset_mask": mask})
    o2, i2 = sync.reset(seed=5, options={"reset_mask": mask.copy()})
    np.testing.assert_array_equal(o1, o2)
    assert set(i1) == set(i2)
    for key in i2:
        assert list(i1[key].ravel()) == list(i2[key].ravel()), key


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"stat": 1}, "unknown reset option"),
        ({"state": np.zeros((2, 4))}, "shape"),
        ({"state": np.tile([1.3, 1.6, 0, 0], (N, 1))}, "non-terminal region"),
        ({"exo_state": np.tile([0, 2.0], (N, 1))}, "norm"),
        ({"reset_mask": np.zeros(N, bool)}, "at least one"),
        ({"reset_mask": np.ones(N - 1, bool)}, "shape"),
    ],
)
def test_invalid_reset_options(options, match):
    vec = PendubotTrackVectorEnv(N)
    with pytest.raises(ValueError, match=match):
        vec.reset(options=options)


def _one_bad(value, dtype):
    a = np.zeros((N, 1), dtype)
    a[N // 2, 0] = value
    return a


@pytest.mark.parametrize(
    "actions",
    [
        np.full((N, 1), np.nan),
        _one_bad(np.nan, np.float32),  # the compiled fast path for float32 and float64
        _one_bad(np.inf, np.float32),
        _one_bad(-np.inf, np.float64),
        np.array([[0.0]] * (N - 1) + [[np.nan]], dtype=object),  # the generic path
        np.zeros((N,)),
        np.zeros((N + 1, 1)),
        np.zeros((N, 2)),
        "a",
        None,
    ],
)
def test_invalid_actions_raise_value_error(actions):
    vec = PendubotTrackVectorEnv(N)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="actions"):
        vec.step(actions)
    vec.step(np.zeros((N, 1), np.float32))


def test_actions_are_clipped_and_constructor_arguments_are_validated_by_the_single_env():
    vec = PendubotTrackVectorEnv(2)
    vec.reset(seed=0)
    *_, info = vec.step(np.array([[7.0], [-7.0]], np.float32))
    np.testing.assert_array_equal(info["torque"], [4.0, -4.0])
    with pytest.raises(ValueError, match="dt"):
        PendubotTrackVectorEnv(2, dt=0.0)
    with pytest.raises(TypeError):
        PendubotTrackVectorEnv(2, frobnicate=1)
    with pytest.raises(ValueError, match="num_envs"):
        PendubotTrackVectorEnv(0)


def test_seeding_is_deterministic_and_generators_are_per_env():
    a, b = PendubotTrackVectorEnv(3), PendubotTrackVectorEnv(3)
    oa, _ = a.reset(seed=[1, 2, 3])
    ob, _ = b.reset(seed=1)
    np.testing.assert_array_equal(oa, ob)
    assert a.np_random_seed == (1, 2, 3) and len(set(map(id, a.np_random))) == 3
    oc, _ = a.reset()  # continues each generator: a new random start
    assert not np.array_equal(oa, oc)


def test_rgb_array_render_gives_one_frame_per_env():
    vec = PendubotTrackVectorEnv(2, render_mode="rgb_array")
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and frames[0].shape == (500, 500, 3)
    vec.close()


def test_generators_stay_in_step_with_the_single_envs_through_autoresets():
    """The compiled PCG64 draws advance each sub-env's generator exactly as the single env's."""
    vec, sync = make_pair(3)
    vec.reset(seed=7)
    sync.reset(seed=7)
    rng = np.random.default_rng(2)
    resets = 0
    for _ in range(150):
        a = rng.uniform(-1.5, 1.5, (3, 1)).astype(np.float32)
        resets += int(np.sum(vec.step(a)[2])) + 0 * len(sync.step(a))
    assert resets >= 2
    for g_vec, g_sync in zip(vec.unwrapped.np_random, sync.unwrapped.np_random, strict=True):
        assert g_vec.bit_generator.state == g_sync.bit_generator.state


def test_info_masks_are_all_true_after_a_step_and_the_mask_after_a_masked_reset():
    """Every key of a step's info has its `_key` mask, a writable array as
    SyncVectorEnv's: all True after a step, the reset mask after a partial reset."""
    vec = PendubotTrackVectorEnv(4)
    vec.reset(seed=0)
    info = vec.step(np.zeros((4, 1), np.float32))[-1]
    keys = [k for k in info if not k.startswith("_")]
    assert len(keys) == 11  # v1 added reward_tracking_wide and reward_posture
    for key in keys:
        m = info[f"_{key}"]
        assert m.dtype == np.bool_ and m.shape == (4,) and m.all() and m.flags.writeable
    mask = np.array([True, False, True, False])
    _, info = vec.reset(options={"reset_mask": mask})
    for key in keys:
        np.testing.assert_array_equal(info[f"_{key}"], mask)
        assert info[f"_{key}"].flags.writeable
    assert list(info["termination_reason"]) == ["", None, "", None]
    info = vec.step(np.zeros((4, 1), np.float32))[-1]
    assert all(info[f"_{key}"].all() for key in keys)


def test_info_arrays_kept_by_a_caller_never_change():
    """Every step hands out new arrays: what a caller kept stays as it was."""
    vec = PendubotTrackVectorEnv(8, init_angle_range=0.5)
    vec.reset(seed=3)
    kept = []
    for _ in range(300):
        obs, reward, _, _, info = vec.step(np.ones((8, 1), np.float32))
        kept.append(
            (obs, reward, info, obs.copy(), reward.copy(), list(info["termination_reason"]))
        )
        assert list(info["termination_reason"]) == [TERMINATION_REASONS[c] for c in vec.batch.code]
    for obs, reward, info, obs0, reward0, reasons in kept:
        np.testing.assert_array_equal(obs, obs0)
        np.testing.assert_array_equal(reward, reward0)
        assert list(info["termination_reason"]) == reasons


def test_step_before_reset_raises_like_the_single_env():
    vec = PendubotTrackVectorEnv(2)
    with pytest.raises(RuntimeError, match="before reset"):
        vec.step(np.zeros((2, 1), np.float32))
