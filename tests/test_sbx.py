"""The SBX (sbx-rl, JAX) back-end: the registry's ``sbx_*`` entries, their model file (save,
load, refusals), ``pendubot train``/``evaluate``/``compare`` on it and ``--resume``.

The trainings are a few hundred env-steps on 8x8 nets: these tests check the plumbing, never
learning. The ``sbx`` extra is part of the test install (``.ci/run``): nothing here is skipped."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import threading
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import flax.linen as nn
import jax
import numpy as np
import pytest
import sbx
from stable_baselines3.common.callbacks import BaseCallback
from training_callbacks import InterruptAt

from agents.algos import ALGO_NAMES, ALGORITHMS, BACKENDS, AlgoSpec, get_algo
from agents.cli import main
from agents.policies.registry import make_policy
from agents.policies.sb3_models import (
    METADATA_NAME,
    deterministic_action,
    load_agent,
    read_metadata,
    save_agent,
)
from agents.policies.sbx_models import bucket_size, sbx_action, shapes_only_init, state_names
from agents.rl.config import (
    HYPERPARAMS_DIR,
    TrainOptions,
    load_hyperparams,
    read_config,
    update_to_data,
)
from agents.rl.train import TrainingInterrupted, train
from agents.rl.vec_env import PendubotSB3VecEnv

SBX = {"sbx_sac": sbx.SAC, "sbx_td3": sbx.TD3, "sbx_tqc": sbx.TQC, "sbx_crossq": sbx.CrossQ}
#: observations inside the env's box (angles, rates, reference states)
OBS = np.array(
    [[1.5, 0.1, 0.0, 0.0, 0.0, 1.0], [1.6, -0.2, 0.3, -0.5, 0.5, 0.8], [1.2, 0.4, 1.0, 2.0, -1, 0]],
    np.float32,
)
TINY = {  # one env (the v2 entries collect on 16): the resume test counts transitions
    "n_envs": 1,
    "learning_starts": 50,
    "buffer_size": 1000,
    "batch_size": 32,
    "train_freq": 8,
    "gradient_steps": 2,
    "policy_kwargs": {"net_arch": [8, 8]},
    "env_kwargs": {"episode_duration": 0.5},
}
RUN = {"eval_episodes": 1, "eval_freq": 128, "eval_duration": 0.5, "progress_bar": False}


def _model(algo: str, steps: int = 200, seed: int = 0, net: int = 8):
    """A model of ``algo`` trained ``steps`` env-steps on 2 batched envs."""
    env = PendubotSB3VecEnv(2, episode_duration=0.5)
    model = SBX[algo](
        "MlpPolicy",
        env,
        learning_starts=50,
        buffer_size=1000,
        batch_size=32,
        policy_kwargs={"net_arch": [net, net]},
        seed=seed,
        verbose=0,
    )
    return model.learn(steps)


@pytest.fixture(scope="module")
def crossq_file(tmp_path_factory):
    """A trained sbx_crossq model saved by save_agent, and the model itself."""
    model = _model("sbx_crossq")
    path = save_agent(model, tmp_path_factory.mktemp("m") / "model", algo="sbx_crossq",
                      env_kwargs={"episode_duration": 0.5})  # fmt: skip
    return path, model


# ------------------------------------------------------------------------------- registry
def test_the_registry_has_the_four_sbx_entries_with_their_backend():
    sbx_names = {n for n, s in ALGORITHMS.items() if s.backend == "sbx"}
    assert sbx_names == set(SBX) and set(SBX) <= set(ALGO_NAMES)
    assert BACKENDS == ("sb3", "sbx")
    for name, cls in SBX.items():
        spec = get_algo(name)
        twin = get_algo(name.removeprefix("sbx_"))
        assert spec.sb3_class() is cls and spec.replay_buffer and twin.backend == "sb3"
        assert spec.actor == twin.actor and spec.policy in cls.policy_aliases
        assert not spec.supports_bc  # BC trains torch actors
    with pytest.raises(ValueError, match="backend must be one of"):
        AlgoSpec("x", "sbx:SAC", "MlpPolicy", "x.yml", "squashed", True, "jax")


def test_a_missing_sbx_names_its_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "sbx", None)  # import sbx now raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'pendubot\[rl,sbx\]' \(sbx-rl and jax\)"):
        get_algo("sbx_sac").sb3_class()


@pytest.mark.parametrize("algo", sorted(SBX))
def test_an_sbx_entry_has_its_twins_values_but_gsde(algo):
    """The same values as the SB3 twin's file, but gSDE (off) and log_std_init (absent),
    which SBX's actors do not implement."""
    twin = algo.removeprefix("sbx_")
    for env_id in ("PendubotTrack-v0", "PendubotTrack-v1", "PendubotTrack-v2"):
        hp, sources = load_hyperparams(algo, env_id=env_id)
        ref, _ = load_hyperparams(twin, env_id=env_id)
        differ = {k for k in set(hp) | set(ref) if hp.get(k) != ref.get(k)}
        assert differ <= {"use_sde", "policy_kwargs"}, differ
        assert hp.get("use_sde", False) is False
        ref_pk = {k: v for k, v in ref["policy_kwargs"].items() if k != "log_std_init"}
        assert hp["policy_kwargs"] == ref_pk
        for key in differ:
            assert "SBX" in sources[key]  # the comment says why


@pytest.mark.parametrize("twin", ["sac", "tqc", "crossq"])
def test_the_sb3_as_sbx_variant_gives_the_sb3_entry_its_sbx_twins_values(twin):
    """agents/hyperparams/variants/ALGO_as_sbx.yml makes the two back-ends train one entry
    (the SB3-against-SBX grid of docs/rl.md): with it the SB3 v2 entry's hyperparameters are
    the SBX entry's, key for key; without it they differ (gSDE)."""
    variant = read_config(HYPERPARAMS_DIR / "variants" / f"{twin}_as_sbx.yml")
    sbx_hp, _ = load_hyperparams(f"sbx_{twin}")
    plain, _ = load_hyperparams(twin)
    assert plain != sbx_hp
    hp, sources = load_hyperparams(twin, overrides=variant)
    assert hp == sbx_hp
    assert set(variant) == {"use_sde", "policy_kwargs"}
    assert all(sources[k] == "--config" for k in variant)


def test_the_update_to_data_ratio_is_gradient_steps_per_transition():
    # by hand: 8 env-steps between updates of 8 gradient steps = 1 per transition; 16
    # env-steps and 4 gradient steps = 0.25, whether in 1 env or 16 (one vector step)
    assert update_to_data("sbx_sac", {"train_freq": 8, "gradient_steps": 8}, 1) == 1.0
    assert update_to_data("sbx_sac", {"train_freq": 8, "gradient_steps": 8}, 16) == 1.0
    assert update_to_data("sac", {"train_freq": 16, "gradient_steps": 4}, 16) == 0.25
    assert update_to_data("td3", {"train_freq": 16, "gradient_steps": 4}, 1) == 0.25
    assert update_to_data("sac", {"train_freq": [1, "episode"], "gradient_steps": 4}, 1) is None
    assert update_to_data("ppo", {}, 4) is None


# ------------------------------------------------------------------------- save and load
@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(SBX))
def test_a_saved_sbx_model_loads_and_predicts_as_the_model(tmp_path, algo):
    model = _model(algo)
    path = save_agent(model, tmp_path / "m.zip", algo=algo, env_kwargs={"dt": 0.01})
    agent = load_agent(algo, path)
    assert agent.algo == algo and isinstance(agent.model, SBX[algo])
    expected = model.predict(OBS, deterministic=True)[0]
    # the same parameters through the same jitted function: equal to float32 rounding
    np.testing.assert_allclose(agent.predict(OBS)[0], expected, rtol=0, atol=1e-6)
    np.testing.assert_allclose(deterministic_action(model, OBS), expected, rtol=0, atol=1e-6)
    # ... and the parameters are the trained ones: a model of another seed acts otherwise
    other = _model(algo, steps=0, seed=1).predict(OBS, deterministic=True)[0]
    assert np.max(np.abs(other - expected)) > 1e-3


def test_the_sbx_file_holds_metadata_and_msgpack_states_but_no_pickle(crossq_file):
    path, model = crossq_file
    with zipfile.ZipFile(path) as archive:
        assert sorted(archive.namelist()) == [METADATA_NAME, "sbx_state.msgpack"]
    meta = read_metadata(path)
    assert meta["algo"] == "sbx_crossq" and meta["backend"] == "sbx"
    assert meta["policy_kwargs"]["net_arch"] == [8, 8]
    assert meta["env_kwargs"] == {"episode_duration": 0.5}
    agent = load_agent("auto", path)
    np.testing.assert_allclose(
        agent.predict(OBS[0])[0], model.predict(OBS[0], deterministic=True)[0], atol=1e-6
    )
    assert agent.predict(OBS[0])[0].shape == (1,)  # unbatched in, unbatched out


@pytest.mark.slow
def test_evaluate_and_compare_load_an_sbx_model(crossq_file, tmp_path, capsys):
    path, _ = crossq_file
    rc = main(["evaluate", "--policy", f"sbx_crossq:{path}", "--episodes", "1"])
    assert rc == 0 and "sbx_crossq" in capsys.readouterr().out
    out = tmp_path / "cmp"
    rc = main(["compare", "--policy", f"sbx_crossq:{path}", "--quick", "--grid", "0",
               "--out", str(out)])  # fmt: skip
    assert rc == 0
    assert any("sbx_crossq" in p.read_text() for p in out.glob("*.md"))
    policy = make_policy(f"sbx_crossq:{path}", dt=0.01)
    assert np.all(np.abs(policy.predict(OBS)[0]) <= 1.0)


def test_a_loaded_sbx_model_has_the_saved_step_count(crossq_file, tmp_path):
    """The fixture's model learned 200 env-steps on 2 envs: its num_timesteps, 200, comes back
    on load (a fresh SBX model starts at 0). A file written before the count was recorded
    gets the ``rl_env_steps`` that ``pendubot train`` puts in ``extra``; one without either,
    0."""
    path, model = crossq_file
    assert model.num_timesteps == 200
    assert read_metadata(path)["num_timesteps"] == 200
    assert load_agent("sbx_crossq", path).model.num_timesteps == 200

    def older(extra):
        def edit(meta):
            return {**{k: v for k, v in meta.items() if k != "num_timesteps"}, "extra": extra}

        return edit

    trained = _rewrite(path, tmp_path / "train.zip", meta=older({"rl_env_steps": 4096}))
    assert load_agent("sbx_crossq", trained).model.num_timesteps == 4096
    bare = _rewrite(path, tmp_path / "bare.zip", meta=older({}))
    assert load_agent("sbx_crossq", bare).model.num_timesteps == 0


def _rewrite(src: Path, dst: Path, drop=(), meta=None) -> Path:
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(dst, "w") as b:
        for name in a.namelist():
            if name in drop:
                continue
            data = a.read(name)
            if name == METADATA_NAME and meta is not None:
                data = json.dumps(meta(json.loads(data))).encode()
            b.writestr(name, data)
    return dst


def _bad_files(src: Path, tmp: Path) -> dict[str, tuple[Path, str, str]]:
    """name -> (file, algo asked for, what the one-line error says)."""
    wide = {"net_arch": [16, 16]}
    nan = {"mean": [float("nan")] * 6, "var": [1.0] * 6, "clip_obs": 10.0, "epsilon": 1e-8}
    notzip = tmp / "notzip.zip"
    notzip.write_bytes(b"this is not a zip")
    truncated = tmp / "truncated.zip"
    truncated.write_bytes(src.read_bytes()[:300])
    return {
        "not a zip": (notzip, "sbx_crossq", "not a valid zip"),
        "truncated": (truncated, "sbx_crossq", "not a valid zip"),
        "wrong algo": (src, "sbx_sac", "holds a sbx_crossq model, not sbx_sac"),
        "the SB3 twin": (src, "crossq", "holds a sbx_crossq model, not crossq"),
        "no state": (
            _rewrite(src, tmp / "nostate.zip", drop={"sbx_state.msgpack"}),
            "sbx_crossq",
            "missing ['sbx_state.msgpack']",
        ),
        "no metadata": (
            _rewrite(src, tmp / "nometa.zip", drop={METADATA_NAME}),
            "sbx_crossq",
            "missing ['pendubot.json']",
        ),
        "another env": (
            _rewrite(src, tmp / "env.zip", meta=lambda m: {**m, "env_id": "PendubotTrack-v9"}),
            "sbx_crossq",
            "trained on env 'PendubotTrack-v9'",
        ),
        "another net": (
            _rewrite(src, tmp / "net.zip", meta=lambda m: {**m, "policy_kwargs": wide}),
            "sbx_crossq",
            "actor_state has arrays of other shapes",
        ),
        "NaN statistics": (
            _rewrite(src, tmp / "nan.zip", meta=lambda m: {**m, "obs_normalization": nan}),
            "sbx_crossq",
            "must be finite",
        ),
        "negative step count": (
            _rewrite(src, tmp / "steps.zip", meta=lambda m: {**m, "num_timesteps": -5}),
            "sbx_crossq",
            "num_timesteps must be an integer >= 0, got -5",
        ),
    }


def test_bad_sbx_files_are_one_line_value_errors_and_exit_2(crossq_file, tmp_path, capsys):
    path, _ = crossq_file
    for case, (bad, algo, says) in _bad_files(path, tmp_path).items():
        with pytest.raises(ValueError) as exc:
            load_agent(algo, bad)
        assert says in str(exc.value) and "\n" not in str(exc.value), (case, exc.value)
        rc = main(["evaluate", "--policy", f"{algo}:{bad}", "--episodes", "1"])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and says in err and len(err.splitlines()) == 1, (case, err)
        assert "Traceback" not in err


def test_a_file_of_sbxs_own_save_is_refused_saying_why(crossq_file, tmp_path, capsys):
    _, model = crossq_file
    model.save(tmp_path / "native.zip")  # SBX's own save: the policy pickled in data
    with pytest.raises(ValueError, match="saved by SBX's own save") as exc:
        load_agent("sbx_crossq", tmp_path / "native.zip")
    assert "pendubot.json" in str(exc.value) and "save_agent" in str(exc.value)
    rc = main(["evaluate", "--policy", f"sbx_crossq:{tmp_path / 'native.zip'}"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "saved by SBX's own save" in err and len(err.splitlines()) == 1


# --------------------------------------------------------------------- train and resume
@pytest.mark.slow
def test_pendubot_train_writes_an_sbx_model_with_its_metadata(tmp_path, capsys):
    out = tmp_path / "run"
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps(TINY))
    rc = main(["train", "--algo", "sbx_td3", "--timesteps", "256", "--n-envs", "2",
               "--config", str(cfg), "--out", str(out), "--eval-episodes", "1",
               "--eval-duration", "0.5", "--quiet"])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    config = json.loads((out / "config.json").read_text())
    # train_freq 8 env-steps on 2 envs = 4 vector steps, 2 gradient steps: 2 / 8 transitions
    assert config["vec_schedule"] == {"train_freq": 4, "gradient_steps": 2}
    assert config["update_to_data"] == 0.25
    for name in ("model.zip", "best_model.zip"):
        agent = load_agent("sbx_td3", out / name)
        assert agent.metadata["env_id"] == "PendubotTrack-v2"
        assert agent.metadata["extra"]["seed"] == 0
        assert isinstance(agent.model, sbx.TD3) and agent.predict(OBS)[0].shape == (3, 1)


class _Look(BaseCallback):
    """The step count, the replay buffer's position and the actor's optimiser step at the
    start of training."""

    def _on_training_start(self) -> None:
        self.start = int(self.model.num_timesteps)
        self.pos = int(self.model.replay_buffer.pos)
        self.actor_step = int(self.model.policy.actor_state.step)
        self.qf_step = int(self.model.policy.qf_state.step)

    def _on_step(self) -> bool:
        return True


@pytest.mark.slow
def test_an_interrupted_sbx_run_resumes_with_its_optimiser_and_buffer(tmp_path):
    opts = {"algo": "sbx_sac", "out": tmp_path / "r", "config": TINY, "timesteps": 512, **RUN}
    with pytest.raises(TrainingInterrupted):
        train(TrainOptions(**opts), callbacks=[InterruptAt(300)])
    latest = json.loads((tmp_path / "r" / "checkpoint" / "latest.json").read_text())
    saved = latest["state"]["rl_env_steps"]
    assert 50 < saved <= 300 and saved % 8 == 0  # whole rollouts of train_freq 8
    look = _Look()
    res = train(TrainOptions(**opts, resume=True), callbacks=[look])
    assert look.start == saved and res.rl_env_steps == 512
    assert look.pos == saved  # one env: one transition per env-step, all kept
    # the optimiser states go on: 2 gradient steps per 8 env-steps after learning_starts
    # (a fresh model's count would be 0)
    assert look.qf_step >= 2 * ((saved - 50) // 8)
    assert look.actor_step > 0
    assert load_agent("sbx_sac", tmp_path / "r").metadata["algo"] == "sbx_sac"


def test_behaviour_cloning_and_residuals_are_refused_for_sbx(tmp_path):
    with pytest.raises(ValueError, match="--bc does not support sbx_sac"):
        TrainOptions(algo="sbx_sac", out=tmp_path, bc=True)
    TrainOptions(algo="sbx_sac", out=tmp_path, prefill=10)  # SB3's replay buffer: accepted
    with pytest.raises(ValueError, match="--residual has no hyperparameters for sbx_td3"):
        load_hyperparams("sbx_td3", residual=True)


# --------------------------------------------------- the jitted predict's batch sizes, the load
@contextlib.contextmanager
def _compiles() -> Iterator[list[str]]:
    """The names of the programs XLA compiles inside the context (one ``jax.monitoring``
    backend-compile event each, e.g. ``jit(select_action)``)."""
    names: list[str] = []

    def listen(event: str, duration: float, **kwargs: Any) -> None:
        if event.endswith("backend_compile_duration"):
            names.append(str(kwargs.get("fun_name")))

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield names
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)


def _obs(n: int, seed: int = 0) -> np.ndarray:
    """``n`` observations inside the env's box, float32 (what SB3Agent gives the model)."""
    rng = np.random.default_rng(seed)
    scale = np.array([1.5, 1.5, 5.0, 5.0, 1.3, 1.3])
    return (rng.uniform(-1, 1, (n, 6)) * scale).astype(np.float32)


@pytest.fixture(scope="module")
def td3_model():
    """An untrained sbx_td3 model (the shipped SBX agent's algorithm) on 8x8 nets."""
    return _model("sbx_td3", steps=0)


def test_a_batch_runs_at_the_next_power_of_two_of_at_least_8_rows():
    by_hand = {0: 8, 1: 8, 7: 8, 8: 8, 9: 16, 16: 16, 17: 32, 89: 128, 404: 512, 1681: 2048}
    assert {n: bucket_size(n) for n in by_hand} == by_hand
    with pytest.raises(ValueError, match="n >= 0 rows, got -1"):
        bucket_size(-1)


@pytest.mark.parametrize("which", ["sbx_td3", "sbx_crossq"])
def test_the_padding_rows_leave_the_real_actions_to_the_bit(which, td3_model, crossq_file):
    """TD3's actor and CrossQ's (batch renormalisation, in evaluation mode): the rows that
    pad a batch, whatever their values, do not change the real rows' actions (compared to
    the bit: a network whose rows mixed would fail). Against the unpadded call, another batch
    size, the actions agree to float32 rounding: XLA's CPU matrix product may sum in another
    order for another number of rows (measured at most 2.4e-7, 2 units in the last place at
    1); the tolerance, 1e-6, is 8 of them."""
    model = td3_model if which == "sbx_td3" else crossq_file[1]
    for n in (1, 3, 8, 13, 45, 89):
        x = _obs(n, seed=n)
        action = sbx_action(model, x)
        assert action.shape == (n, 1) and action.dtype == np.float32
        junk = 100.0 * _obs(bucket_size(n) - n, seed=n + 1)  # far outside the env's box
        other = model.predict(np.concatenate([x, junk]), deterministic=True)[0][:n]
        np.testing.assert_array_equal(action, other)
        unpadded = model.predict(x, deterministic=True)[0]
        np.testing.assert_allclose(action, unpadded, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(deterministic_action(model, x), action)


def test_a_shrinking_batch_compiles_the_jitted_predict_once_per_bucket(td3_model):
    """A compacted closed loop shrinks its batch as starts fall: 200 sizes here, 1 to 200
    rows, compile TD3's jitted predict for its 6 buckets (8 to 256 rows) at most, not 200
    times. The count counts: an unpadded predict of 3 sizes not seen yet compiles 3 times."""
    x = _obs(203)
    with _compiles() as names:
        for n in range(200, 0, -1):
            sbx_action(td3_model, x[:n])
    assert 1 <= len([f for f in names if "select_action" in f]) <= 6, names
    with _compiles() as names:
        for n in (201, 202, 203):
            td3_model.predict(x[:n], deterministic=True)
    assert len([f for f in names if "select_action" in f]) == 3, names


def test_shapes_only_init_gives_zeros_compiles_nothing_and_is_local():
    """Inside the context a flax init, in this thread, is zeros of the real init's shapes and
    dtypes and compiles no program; another thread's init is the real one; on leaving, also
    by an exception, ``Module.init`` is flax's again."""
    dense, key, x = nn.Dense(5), jax.random.PRNGKey(0), np.ones((2, 3), np.float32)
    real = dense.init(key, x)  # compiled now: the thread's init below compiles nothing new
    original = nn.Module.init
    elsewhere: list[Any] = []
    with _compiles() as names, shapes_only_init():
        zeros = dense.init(key, x)
        thread = threading.Thread(target=lambda: elsewhere.append(dense.init(key, x)))
        thread.start()
        thread.join()
    assert names == []
    shapes = jax.tree_util.tree_map(lambda a: (a.shape, a.dtype), real)
    assert jax.tree_util.tree_map(lambda a: (a.shape, a.dtype), zeros) == shapes
    assert all(not np.any(np.asarray(a)) for a in jax.tree_util.tree_leaves(zeros))
    assert np.any(np.asarray(real["params"]["kernel"]))  # the real init is not zeros
    jax.tree_util.tree_map(np.testing.assert_array_equal, elsewhere[0], real)
    assert nn.Module.init is original
    with pytest.raises(RuntimeError, match="inside"), shapes_only_init():
        raise RuntimeError("inside")
    assert nn.Module.init is original


def test_shapes_only_init_gives_a_train_state_a_zero_optimiser_state_and_puts_create_back():
    """Inside the context, flax's ``TrainState.create`` gives an optimiser state of zeros of
    the real one's shapes and dtypes (here one that is not zeros: the injected learning rate)
    and compiles nothing; on leaving, ``create`` is flax's again, whose state is the real one."""
    import optax
    from flax.training.train_state import TrainState

    params = {"w": np.ones((3, 4), np.float32), "b": np.ones(4, np.float32)}
    tx = optax.inject_hyperparams(optax.adam)(learning_rate=0.25)
    real = TrainState.create(apply_fn=None, params=params, tx=tx).opt_state  # compiled now
    with _compiles() as names, shapes_only_init():
        zeros = TrainState.create(apply_fn=None, params=params, tx=tx).opt_state
    assert names == []
    assert jax.tree_util.tree_structure(zeros) == jax.tree_util.tree_structure(real)
    shape = jax.tree_util.tree_map(lambda a: (np.shape(a), np.asarray(a).dtype), real)
    assert jax.tree_util.tree_map(lambda a: (np.shape(a), np.asarray(a).dtype), zeros) == shape
    assert all(not np.any(np.asarray(a)) for a in jax.tree_util.tree_leaves(zeros))
    assert float(real.hyperparams["learning_rate"]) == 0.25  # the real state is not zeros
    after = TrainState.create(apply_fn=None, params=params, tx=tx).opt_state
    assert float(after.hyperparams["learning_rate"]) == 0.25


def test_a_loaded_models_train_states_outside_the_file_are_initialised_for_real(
    crossq_file, monkeypatch
):
    """The entropy coefficient's train state is the model's, not the policy's, and not in
    the file: load_sbx initialises its optimiser for real after the shapes-only build. With
    an optimiser whose state is not zeros (Adam with its learning rate injected, put in place
    of SBX's Adam for this test), the loaded state holds the real learning rate, not 0."""
    import optax

    adam = optax.adam
    monkeypatch.setattr(optax, "adam", optax.inject_hyperparams(adam))
    path, model = crossq_file
    loaded = load_agent("sbx_crossq", path).model
    lr = loaded.ent_coef_state.opt_state.hyperparams["learning_rate"]
    assert float(lr) == pytest.approx(float(loaded.lr_schedule(1))) and float(lr) > 0
    np.testing.assert_array_equal(
        deterministic_action(loaded, OBS), deterministic_action(model, OBS)
    )


@pytest.mark.parametrize("algo", sorted(SBX))
def test_an_sbx_model_built_in_shapes_only_init_has_zero_networks(algo):
    """What :func:`load_sbx` restores over: every state of the fresh policy (its networks,
    their targets, CrossQ's batch statistics, the optimiser states) is zeros of the real
    shapes. The loads of this file's other tests check that the restored model predicts as
    the saved one."""
    env = PendubotSB3VecEnv(1, episode_duration=0.5)
    kw = {"policy_kwargs": {"net_arch": [8, 8]}, "buffer_size": 1, "seed": 0, "verbose": 0}
    with shapes_only_init():
        fresh = SBX[algo]("MlpPolicy", env, **kw)
    real = SBX[algo]("MlpPolicy", env, **kw)
    names = state_names(real.policy)
    assert names == state_names(fresh.policy) and "actor_state" in names
    for name in names:
        a, b = getattr(fresh.policy, name), getattr(real.policy, name)
        leaves = jax.tree_util.tree_leaves(a.params)
        assert leaves and all(not np.any(np.asarray(v)) for v in leaves)
        assert [np.shape(v) for v in leaves] == [
            np.shape(v) for v in jax.tree_util.tree_leaves(b.params)
        ]


@pytest.mark.slow
def test_only_the_sbx_model_file_imports_jax():
    """Every module of the package but :mod:`agents.policies.sbx_models`, and the SB3 shipped
    agents loaded, leave jax, flax, optax and sbx unimported: only an SBX agent pays for them
    (a fresh interpreter, checked on ``sys.modules``)."""
    code = (
        "import importlib, pkgutil, sys\n"
        "import agents, benchmarks, controllers, pendubot_env\n"
        "for pkg in (agents, benchmarks, controllers, pendubot_env):\n"
        "    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "        if not m.name.endswith(('.sbx_models', '.__main__')):\n"
        "            importlib.import_module(m.name)\n"
        "from agents.policies.registry import make_policy\n"
        "for name in ('shipped:ppo', 'shipped:bc_ppo', 'shipped:residual'):\n"
        "    make_policy(name)\n"
        "print([m for m in ('jax', 'flax', 'optax', 'sbx') if m in sys.modules])\n"
        "import agents.policies.sbx_models\n"
        "print('jax' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[:2] == ["[]", "True"], out.stdout + out.stderr
