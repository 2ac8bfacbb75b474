"""The batched PendubotTrack-v0 against Gymnasium's SyncVectorEnv over the single env."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pendubot_env  # noqa: F401
from pendubot_env._trig import SINCOS_MAX_ARG, sincos, sincos_reduced
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.integrators import rk4_kernel, rk4_soa_kernel
from pendubot_env.task import TERMINATION_REASONS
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


def test_reduced_sincos_matches_the_c_library_within_one_ulp():
    rng = np.random.default_rng(0)
    x = np.r_[rng.uniform(-10, 10, 20000), rng.uniform(-SINCOS_MAX_ARG, SINCOS_MAX_ARG, 20000)]
    x = np.r_[x, 0.0, -0.0, np.pi, np.pi / 2, -np.pi / 4, 1e-300]
    s, c = np.array([sincos_reduced(v) for v in x]).T
    for got, ref in ((s, np.sin(x)), (c, np.cos(x))):
        ulp = np.spacing(np.abs(ref))
        assert np.max(np.abs(got - ref) / ulp) <= 1.0
    assert np.all(np.isnan(sincos_reduced(2 * SINCOS_MAX_ARG)))
    assert sincos(1e7) == (np.sin(1e7), np.cos(1e7))  # checked version falls back


def test_soa_kernel_is_bit_identical_to_the_scalar_kernel_even_out_of_range(params):
    rng = np.random.default_rng(3)
    x = np.c_[rng.uniform(-3, 3, (64, 2)), rng.uniform(-5, 5, (64, 2))]
    x[0, 0] = 5000.0  # beyond SINCOS_MAX_ARG: recomputed by the scalar kernel
    tau = rng.uniform(-4, 4, 64)
    out = np.empty((4, 64))
    rk4_soa_kernel(np.ascontiguousarray(x.T), tau, 0.0025, 4, params.coefficients, out)
    for i in range(64):
        ref = rk4_kernel(*x[i], tau[i], 0.0025, 4, params.coefficients)
        assert tuple(out[:, i]) == ref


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


def test_termination_reasons_kept_by_a_caller_never_change():
    """Arrays (and views, and info dicts) a caller keeps never change in later steps; an
    array nobody holds is refilled; none can be changed in place."""
    vec = PendubotTrackVectorEnv(8)
    vec.reset(seed=0)
    push = np.full((8, 1), 1.0, np.float32)  # every sub-env falls within ~1 s
    kept, views, dicts, snapshots = [], [], [], []
    for t in range(200):
        info = vec.step(push)[-1]
        reasons = info["termination_reason"]
        assert reasons.dtype == object and not reasons.flags.writeable
        # the reasons of this step, from the codes the kernel wrote
        assert list(reasons) == [TERMINATION_REASONS[c] for c in vec.batch.code]
        if t % 4 == 0:
            kept.append(reasons)
            snapshots.append(list(reasons))
        elif t % 4 == 1:
            views.append((reasons[2:], list(reasons[2:])))
        elif t % 4 == 2:
            dicts.append((info, list(reasons)))
        else:
            with pytest.raises(ValueError):
                reasons[:] = "scribbled"
            with pytest.raises(ValueError):
                reasons.flags.writeable = True
        del info, reasons
    assert any(s != [""] * 8 for s in snapshots)  # terminations happened
    for arr, snap in zip(kept, snapshots, strict=True):
        assert list(arr) == snap
    for view, snap in views:
        assert list(view) == snap
    for info, snap in dicts:
        assert list(info["termination_reason"]) == snap
    assert vec.batch._reason_arrays.made >= 150  # one for each array a caller kept


def test_termination_reasons_are_reused_in_a_plain_loop():
    """A loop that keeps only the last step's info gets a refilled array, not a new one."""
    vec = PendubotTrackVectorEnv(8)
    vec.reset(seed=0)
    push = np.full((8, 1), 1.0, np.float32)
    seen = set()
    for _ in range(150):
        *_, info = vec.step(push)
        seen.update(info["termination_reason"])
        assert list(info["termination_reason"]) == [TERMINATION_REASONS[c] for c in vec.batch.code]
    assert vec.batch._reason_arrays.made <= 3
    assert seen > {""}  # reasons were written and cleared again


def test_info_masks_are_read_only_all_true_after_a_step_and_fresh_after_a_masked_reset():
    """Every key of a step's info has its `_key` mask: all True and read-only (one array
    for all keys and steps). A partial reset's masks are new arrays equal to the mask."""
    vec = PendubotTrackVectorEnv(4)
    vec.reset(seed=0)
    info = vec.step(np.zeros((4, 1), np.float32))[-1]
    keys = [k for k in info if not k.startswith("_")]
    assert len(keys) == 9
    for key in keys:
        m = info[f"_{key}"]
        assert m.dtype == np.bool_ and m.shape == (4,) and m.all()
        with pytest.raises(ValueError):
            m[0] = False
    mask = np.array([True, False, True, False])
    _, info = vec.reset(options={"reset_mask": mask})
    for key in keys:
        np.testing.assert_array_equal(info[f"_{key}"], mask)
        assert info[f"_{key}"].flags.writeable
    assert list(info["termination_reason"]) == ["", None, "", None]
    info = vec.step(np.zeros((4, 1), np.float32))[-1]
    assert all(info[f"_{key}"].all() for key in keys)


def test_pcg64_kernel_draws_equal_numpy_generator():
    """The compiled PCG64 (128-bit LCG with the i128 high product) reproduces
    Generator.random exactly, across many states, and _mulhi the exact high word."""
    import numba

    from pendubot_env._pcg64 import _mulhi, load_states, random_uniforms, store_states

    @numba.njit
    def mulhi(a, b):
        return _mulhi(a, b)

    rng = np.random.default_rng(11)
    a = rng.integers(0, 2**64, 500, dtype=np.uint64, endpoint=False)
    b = rng.integers(0, 2**64, 500, dtype=np.uint64, endpoint=False)
    a[:3], b[:3] = [0, 2**64 - 1, 2**64 - 1], [2**64 - 1, 2**64 - 1, 1]
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        assert int(mulhi(np.uint64(x), np.uint64(y))) == (x * y) >> 64
        assert int(_mulhi(np.uint64(x), np.uint64(y))) == (x * y) >> 64  # Python version
    gens = [np.random.default_rng(s) for s in range(20)]
    states = np.zeros((20, 4), dtype=np.uint64)
    load_states(gens, range(20), states)
    out = np.empty(257)
    for i in range(20):
        random_uniforms(states, i, out)
        np.testing.assert_array_equal(out, np.random.default_rng(i).random(257))
    store_states(gens, range(20), states)
    for i, g in enumerate(gens):
        ref = np.random.default_rng(i)
        ref.random(257)
        assert g.bit_generator.state == ref.bit_generator.state
