"""Residual RL over the expert (``agents.policies.residual``, ``pendubot train --residual``) and the
randomised batched VecEnv it trains on (``agents.rl.randomized_vec_env``).

Tiny budgets: these tests check the plumbing (the bound, the zero start, clipping, the
expert's state, saving and loading, the CLI), never learning.
"""

from __future__ import annotations

import json
import math
import zipfile

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from agents.cli import main
from agents.evaluation.evaluate import run_conditions
from agents.evaluation.paper import PAPER_EXO_STATE, PAPER_STATE, simulate_closed_loop
from agents.evaluation.suite import default_suite
from agents.policies.registry import make_policy
from agents.policies.residual import (
    DEFAULT_BOUND,
    TRAIN_RANDOMIZATION,
    ExpertBank,
    ResidualPolicy,
    check_bound,
    check_gate,
    surface_gate,
)
from agents.policies.sb3_models import load_agent, read_metadata, save_agent
from agents.rl.config import HYPERPARAMS_DIR, TrainOptions, load_hyperparams
from agents.rl.imitation import RawObsPolicy
from agents.rl.randomized_vec_env import RandomizedSB3VecEnv
from agents.rl.residual_env import ResidualVecEnv, zero_init_residual
from agents.rl.vec_env import PendubotSB3VecEnv
from agents.zoo import read_hyperparams_file
from pendubot_env import ENV_ID_V2, ENV_KWARGS
from pendubot_env.params import PendubotParams

TAU_MAX = 4.0
SHORT = {**ENV_KWARGS[ENV_ID_V2], "episode_duration": 0.3}  # 30 steps


# ----------------------------------------------------------------------------- the bound
@pytest.mark.parametrize("bound", [0.5, 1, 4.0, np.float32(0.25)])
def test_check_bound_accepts_a_positive_torque_up_to_tau_max(bound):
    assert check_bound(bound) == float(bound)


@pytest.mark.parametrize(
    ("bound", "error"),
    [(0.0, ValueError), (-0.5, ValueError), (math.nan, ValueError), (math.inf, ValueError),
     (4.5, ValueError), (True, TypeError), ("0.5", TypeError), (None, TypeError)],
)  # fmt: skip
def test_check_bound_refuses_bad_values(bound, error):
    with pytest.raises(error, match="residual bound"):
        check_bound(bound)


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--residual", "0"], "finite number > 0"), (["--residual", "nan"], "finite number > 0"),
     (["--residual", "5"], "<= tau_max"), (["--residual", "-1"], "finite number > 0"),
     (["--residual", "--bc"], "cannot be combined"),
     (["--residual", "--algo", "td3"], "gaussian or squashed actor")],
)  # fmt: skip
def test_cli_bad_residual_is_a_one_line_error_with_exit_2(tmp_path, capsys, argv, message):
    out = tmp_path / "bad"
    rc = main(["train", "--algo", "ppo", *argv, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


# ------------------------------------------------------------------- models for the tests
def _model(n_envs: int = 8, seed: int = 0, bound: float = DEFAULT_BOUND) -> PPO:
    venv = ResidualVecEnv(PendubotSB3VecEnv(n_envs, **SHORT), bound)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=seed,
                policy_kwargs={"net_arch": [8, 8]}, device="cpu")  # fmt: skip
    zero_init_residual(model)
    return model


def _perturb(model: PPO, scale: float = 0.5) -> None:
    """Non-zero weights in the last layer (an agent whose correction is not zero)."""
    gen = th.Generator().manual_seed(3)
    with th.no_grad():
        layer = model.policy.action_net
        layer.weight.copy_(scale * th.randn(layer.weight.shape, generator=gen))
        layer.bias.fill_(0.3)


def _obs(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 6), dtype=np.float32)
    x[:, 0] = 1.5708 + rng.uniform(-0.2, 0.2, n)
    x[:, 1] = rng.uniform(-0.3, 0.3, n)
    x[:, 2:4] = rng.uniform(-0.5, 0.5, (n, 2))
    phase = rng.uniform(0, 2 * np.pi, n)
    x[:, 4], x[:, 5] = np.sin(phase), np.cos(phase)
    return x


def _save(model: PPO, path, bound: float = DEFAULT_BOUND):
    return save_agent(model, path, algo="ppo", env_kwargs=SHORT, env_id=ENV_ID_V2,
                      residual_bound=bound)  # fmt: skip


# ----------------------------------------------------------- zero residual = the expert
def _suite_conditions():
    # one nominal start, the fastest reference (alpha 0.6: the expert must be rebuilt for
    # it) and a perturbed plant (lc2 +10 %, where the expert falls from seed 2002)
    names = {"nominal/paper", "alpha-0.6/seed2000", "lc2+10%/seed2002"}
    return [c for c in default_suite().conditions if c.name in names]


@pytest.mark.slow
def test_the_untrained_residual_agent_scores_exactly_as_the_expert(tmp_path):
    """The zeroed last layer makes the residual exactly 0, so ``expert + 0`` is the expert's
    float32 action bit for bit: tolerance 0 on every metric (and a perturbed agent differs,
    so the comparison can fail)."""
    model = _model()
    path = _save(model, tmp_path / "zero.zip")
    conds = _suite_conditions()
    kw = {"duration": 12.0, "dt": 0.01}
    expert = run_conditions("expert", conds, **kw)
    zero = run_conditions(f"ppo:{path}", conds, **kw)
    assert [r.metrics for r in zero] == [r.metrics for r in expert]
    assert expert[2].metrics["terminated"]  # the plant on which the expert falls
    _perturb(model, scale=2.0)
    moved = run_conditions(f"ppo:{_save(model, tmp_path / 'moved.zip')}", conds, **kw)
    assert [r.metrics for r in moved] != [r.metrics for r in expert]


def test_zero_init_gives_exactly_zero_mean_action():
    model = _model()
    obs = _obs(64, seed=1)
    aug = np.concatenate([obs, np.zeros((64, 1), np.float32)], axis=1)
    action, _ = model.predict(aug, deterministic=True)
    assert np.array_equal(action, np.zeros_like(action))


# ------------------------------------------------------------------- bound and clipping
class _Constant:
    """An inner policy with a constant action (beyond [-1, 1] to test the clipping)."""

    def __init__(self, value: float) -> None:
        self.value = value

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        assert obs.shape[1] == 7
        return np.full((obs.shape[0], 1), self.value, np.float32), state


@pytest.mark.parametrize("value", [3.0, -3.0, 0.4])
def test_residual_policy_adds_the_bounded_correction_and_clips_the_torque(value):
    bound = 0.8
    expert = make_policy("expert")
    pol = ResidualPolicy(_Constant(value), bound, expert, TAU_MAX)
    obs = _obs(200, seed=2)
    obs[:50, 2] = 8.0  # fast starts: the expert saturates at +-tau_max there
    u1 = np.linspace(-1, 1, 200).reshape(-1, 1)
    action, state = pol.predict(obs, u1)
    a_e, s_e = expert.predict(obs, u1)
    assert np.array_equal(state, s_e)  # the expert's integral advances as it does alone
    want = np.clip(TAU_MAX * a_e.astype(np.float64) + bound * np.clip(value, -1, 1), -4, 4)
    # float32 actions: torques agree to float32 rounding of tau / tau_max (4 x 6e-8 N m)
    assert np.allclose(TAU_MAX * action, want, rtol=0, atol=1e-6)
    assert np.all(np.abs(action) <= 1.0)
    assert np.all(np.abs(TAU_MAX * (action - a_e)) <= bound + 1e-6)
    assert np.any(np.abs(a_e) == 1.0)  # some rows saturated: the clip was exercised


def test_residual_policy_threads_and_resets_the_experts_state():
    expert = make_policy("expert")
    pol = ResidualPolicy(_Constant(0.0), 0.5, expert, TAU_MAX)
    obs = _obs(4, seed=3)
    _, s1 = pol.predict(obs)
    _, s2 = pol.predict(obs, s1)
    _, e1 = expert.predict(obs)
    _, e2 = expert.predict(obs, e1)
    assert np.array_equal(s2, e2) and not np.array_equal(s1, s2)
    _, s3 = pol.predict(obs, s2, episode_start=np.array([True, False, False, True]))
    _, e3 = expert.predict(obs, e2, episode_start=np.array([True, False, False, True]))
    assert np.array_equal(s3, e3)
    single, state = pol.predict(obs[0])
    assert single.shape == (1,) and state.shape == (1, 1)
    with pytest.raises(ValueError, match="shape"):
        pol.predict(np.zeros((2, 7), np.float32))


def test_residual_vec_env_applies_expert_plus_bounded_residual():
    bound = 0.5
    base = PendubotSB3VecEnv(6, full_info=True, **SHORT)
    venv = ResidualVecEnv(base, bound)
    venv.seed(5)
    obs = venv.reset()
    expert = make_policy("expert")
    u1 = None
    actions = np.array([[1.0], [-1.0], [0.3], [7.0], [-7.0], [0.0]], np.float32)
    for _ in range(40):  # beyond the 30-step episodes: resets included
        assert obs.shape == (6, 7)
        a_e, u1_next = expert.predict(obs[:, :6], u1)
        assert np.array_equal(obs[:, 6], a_e.reshape(-1))  # the expert's action is observed
        obs, _, dones, infos = venv.step(actions)
        torque = np.array([info["torque"] for info in infos])
        want = np.clip(TAU_MAX * a_e.reshape(-1) + bound * np.clip(actions[:, 0], -1, 1), -4, 4)
        assert np.allclose(torque, want, rtol=0, atol=1e-6)
        u1 = u1_next.copy()
        u1[dones] = 0.0  # a new episode restarts the expert, as episode_start does
        for i in np.flatnonzero(dones):
            assert infos[i]["terminal_observation"].shape == (7,)


def test_residual_vec_env_refuses_a_bound_above_tau_max():
    with pytest.raises(ValueError, match="<= tau_max"):
        ResidualVecEnv(PendubotSB3VecEnv(2, **SHORT), 4.5)


def test_surface_gate_is_zero_near_the_surface_and_one_off_it():
    sigma = np.array([0.0, -0.01, 0.015, -0.02, 0.5])
    assert np.array_equal(surface_gate(sigma, 0.01), [0.0, 0.0, 0.5, 1.0, 1.0])
    assert np.array_equal(surface_gate(sigma, None), np.ones(5))
    assert check_gate(None) is None and check_gate(0.01) == 0.01
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="residual gate"):
            check_gate(bad)


def test_gated_residual_policy_is_the_expert_on_the_sliding_band():
    """With the gate, rows within ``|sigma| <= sigma_0`` get the expert's action exactly and
    rows beyond ``2 sigma_0`` the full correction."""
    gate = 0.05
    expert = make_policy("expert")
    pol = ResidualPolicy(_Constant(1.0), 0.5, expert, TAU_MAX, gate=gate)
    run = simulate_closed_loop(expert, PAPER_STATE, PAPER_EXO_STATE, 6.0)  # reaching, sliding
    obs = np.concatenate([run["x"], run["w"]], axis=1).astype(np.float32)[::5]
    sigma = np.abs(expert.surface.sigma(obs[:, :4].astype(np.float64), obs[:, 4:6]))
    action, _ = pol.predict(obs)
    a_e, _ = expert.predict(obs)
    on, off = sigma <= gate, sigma >= 2 * gate
    assert on.any() and off.any()
    assert np.array_equal(action[on], a_e[on])
    want = np.clip(a_e[off].astype(np.float64) + 0.5 / TAU_MAX, -1, 1)
    assert np.allclose(action[off], want, rtol=0, atol=1e-7)


# ------------------------------------------------------------------------ save and load
def test_a_gated_agent_loads_with_its_gate(tmp_path):
    model = _model()
    _perturb(model)
    path = save_agent(model, tmp_path / "g.zip", algo="ppo", env_kwargs=SHORT,
                      env_id=ENV_ID_V2, residual_bound=0.5, residual_gate=0.02)  # fmt: skip
    loaded = load_agent("auto", path)
    assert isinstance(loaded, ResidualPolicy) and loaded.gate == 0.02
    rebound = make_policy(f"ppo:{path}", alpha=0.6)
    assert rebound.gate == 0.02 and rebound.expert.alpha == 0.6
    direct = ResidualPolicy(RawObsPolicy(model), 0.5, make_policy("expert"), TAU_MAX, 0.02)
    obs = _obs(32, seed=8)
    assert np.array_equal(loaded.predict(obs)[0], direct.predict(obs)[0])


def test_save_load_round_trip_reproduces_the_actions(tmp_path):
    model = _model()
    _perturb(model)
    path = _save(model, tmp_path / "res.zip", bound=0.7)
    meta = read_metadata(path)
    assert meta["residual"] == {"bound": 0.7, "gate": None, "expert": "expert",
                                "features": ["expert_action"]}  # fmt: skip
    assert meta["observation_space"]["shape"] == [7]
    loaded = load_agent("auto", path)
    assert isinstance(loaded, ResidualPolicy) and loaded.bound == 0.7
    direct = ResidualPolicy(RawObsPolicy(model), 0.7, make_policy("expert"), TAU_MAX)
    obs = _obs(32, seed=4)
    a1, s1 = loaded.predict(obs, deterministic=True)
    a2, s2 = direct.predict(obs, deterministic=True)
    assert np.array_equal(a1, a2) and np.array_equal(s1, s2)
    assert not np.array_equal(a1, make_policy("expert").predict(obs)[0])  # a real correction


def test_a_tampered_residual_record_is_refused(tmp_path):
    path = _save(_model(), tmp_path / "res.zip")
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    meta = json.loads(members["pendubot.json"])
    meta["residual"]["bound"] = 9.0
    members["pendubot.json"] = json.dumps(meta).encode()
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(bad, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    with pytest.raises(ValueError, match="residual bound"):
        load_agent("auto", bad)


# -------------------------------------------------------------------- randomised VecEnv
def test_randomized_vec_env_draws_a_task_per_group_and_ends_every_block():
    venv = RandomizedSB3VecEnv(8, n_groups=4, episode_info=True, **TRAIN_RANDOMIZATION,
                               **{**SHORT, "episode_duration": 1.0})  # fmt: skip
    venv.block_steps = 7
    venv.seed(11)
    venv.reset()
    first = list(venv.tasks)
    assert len({p for p, _ in first}) == 4 and len({e.alpha for _, e in first}) == 4
    for params, exo in first:
        assert 0.15 <= exo.alpha <= 0.6 and 0.5 <= exo.amplitude <= 1.3
        assert 0.0 <= params.mu2 <= 0.015 and 0.75 * 0.4 <= params.m1  # in the ranges
    assert np.array_equal(venv.row_alpha, np.repeat([e.alpha for _, e in first], 2))
    a = np.zeros((8, 1), np.float32)
    for _ in range(6):
        _, _, dones, _ = venv.step(a)
    assert venv.tasks == first
    _, _, dones, infos = venv.step(a)  # the block's end: every row ends its episode
    assert dones.all() and venv.tasks != first
    for info in infos:
        assert "terminal_observation" in info
        assert info["TimeLimit.truncated"] or info["termination_reason"]
    again = RandomizedSB3VecEnv(8, n_groups=4, **TRAIN_RANDOMIZATION,
                                **{**SHORT, "episode_duration": 1.0})  # fmt: skip
    again.seed(11)
    again.reset()
    assert again.tasks == first  # seeded: the same draws


def test_randomized_vec_env_needs_a_multiple_of_n_groups():
    with pytest.raises(ValueError, match="multiple of n_groups"):
        RandomizedSB3VecEnv(10, n_groups=4, **SHORT)


def test_expert_bank_uses_the_expert_of_each_rows_alpha():
    bank = ExpertBank(0.01, TAU_MAX)
    obs = _obs(4, seed=6)
    alphas = np.array([0.3, 0.6, 0.3, 0.6])
    action, _, gates = bank.act(obs, np.zeros(4), alphas)
    assert np.array_equal(gates, np.ones(4))  # no gate: the full bound
    for i, alpha in enumerate(alphas):
        want, _ = make_policy("expert", alpha=float(alpha)).predict(obs[i : i + 1])
        assert action[i] == want[0, 0]
    assert action[0] != make_policy("expert", alpha=0.6).predict(obs[:1])[0][0, 0]


# ------------------------------------------------------- one inner call for every expert
class _RowWise:
    """An inner policy whose action depends on its own row only (an elementwise numpy
    function, so a row's action cannot depend on the batch), counting its calls."""

    def __init__(self) -> None:
        self.calls = 0
        self.w = np.linspace(-1.0, 1.0, 7, dtype=np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        return np.tanh((obs * self.w).sum(axis=1)).astype(np.float32).reshape(-1, 1), state


def test_residuals_on_rows_act_row_for_row_as_each_alone():
    """``on_rows`` (what the evaluation's closed loop uses for an agent's experts of several
    frequencies): every row's action and expert state equal those of its own residual alone,
    bit for bit (tolerance 0), over steps that thread the state and reset some rows, the gate
    on; and the inner model is asked once per call instead of once per expert."""
    inner = _RowWise()
    alphas = (0.3, 0.6, 0.15)
    parts = [
        ResidualPolicy(inner, 0.5, make_policy("expert", alpha=a), TAU_MAX, gate=0.05)
        for a in alphas
    ]
    rows = [np.array([0, 3, 4, 9]), np.array([1, 2, 5]), np.array([6, 7, 8, 10, 11])]
    merged = ResidualPolicy.on_rows(parts, rows, 12)
    assert merged is not None
    state, alone = None, [None, None, None]
    for k in range(4):
        obs = _obs(12, seed=10 + k)
        start = np.zeros(12, dtype=bool) if k != 2 else np.arange(12) % 3 == 0
        calls = inner.calls
        action, state = merged.predict(obs, state, start if k else None)
        assert inner.calls == calls + 1
        for j, (pol, r) in enumerate(zip(parts, rows, strict=True)):
            a, alone[j] = pol.predict(obs[r], alone[j], start[r] if k else None)
            assert np.array_equal(action[r], a) and np.array_equal(state[r], alone[j])
    assert not np.array_equal(make_policy("expert", alpha=0.6).predict(obs)[0],
                              make_policy("expert", alpha=0.3).predict(obs)[0])  # fmt: skip


def test_residuals_on_rows_keep_the_checks_and_refuse_other_policies():
    """The merged residual refuses what one residual refuses (a non-finite observation, a
    wrong shape) before acting; residuals that differ by more than their expert, or other
    policies, are not merged."""
    inner = _RowWise()
    experts = [make_policy("expert", alpha=a) for a in (0.3, 0.6)]
    parts = [ResidualPolicy(inner, 0.5, e, TAU_MAX) for e in experts]
    rows = [np.array([0, 1]), np.array([2, 3])]
    merged = ResidualPolicy.on_rows(parts, rows, 4)
    assert merged is not None
    bad = _obs(4)
    bad[2, 3] = np.nan
    calls = inner.calls
    with pytest.raises(ValueError, match="finite"):
        merged.predict(bad)
    with pytest.raises(ValueError, match="shape"):
        merged.predict(np.zeros((4, 7), np.float32))
    assert inner.calls == calls
    other_bound = ResidualPolicy(inner, 0.25, make_policy("expert", alpha=0.6), TAU_MAX)
    other_inner = ResidualPolicy(_RowWise(), 0.5, make_policy("expert", alpha=0.6), TAU_MAX)
    for second in (other_bound, other_inner, make_policy("expert", alpha=0.6)):
        assert ResidualPolicy.on_rows([parts[0], second], rows, 4) is None


def test_the_suite_asks_a_residual_agent_once_per_control_period(tmp_path, monkeypatch):
    """Conditions of three frequencies and two plants (three experts, four env batches) in
    one closed loop: the agent's model is called once per control period."""
    from agents.policies.sb3_models import SB3Agent

    path = _save(_model(), tmp_path / "zero.zip")
    calls = []
    predict = SB3Agent.predict

    def counting(self, *args, **kwargs):
        calls.append(np.asarray(args[0]).shape[0])
        return predict(self, *args, **kwargs)

    monkeypatch.setattr(SB3Agent, "predict", counting)
    names = {"nominal/paper", "alpha-0.6/seed2000", "alpha-0.15/seed2000", "lc2+10%/seed2000"}
    conds = [c for c in default_suite().conditions if c.name in names]
    res = run_conditions(f"ppo:{path}", conds, duration=0.5, dt=0.01)
    assert len(res) == 4 and calls == [4] * 50


# ------------------------------------------------------------------------------ training
def test_residual_hyperparameters_cite_a_source_for_every_value():
    hp, sources = load_hyperparams("ppo", env_id=ENV_ID_V2, residual=True)
    assert set(hp) == set(sources)
    assert all(s.startswith(("v2 entry", "ours")) for s in sources.values()), sources
    ((_, (_, file_sources)),) = read_hyperparams_file(HYPERPARAMS_DIR / "residual_ppo.yml").items()
    assert set(file_sources) == set(hp)


def test_options_validate_the_residual(tmp_path):
    opts = TrainOptions(algo="ppo", out=tmp_path, residual=0.5)
    assert opts.method_name == "residual+ppo"
    with pytest.raises(ValueError, match="ppo_lstm"):
        TrainOptions(algo="ppo_lstm", out=tmp_path, residual=0.5)


@pytest.mark.slow
def test_cli_residual_training_run_and_evaluate(tmp_path, capsys):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"n_steps": 16, "batch_size": 64, "n_epochs": 1, "n_groups": 2,
                               "eval_plants": 1, "policy_kwargs": {"net_arch": [8, 8]},
                               "env_kwargs": {"episode_duration": 0.2}}))  # fmt: skip
    out = tmp_path / "run"
    rc = main(["train", "--algo", "ppo", "--residual", "0.3", "--timesteps", "128",
               "--n-envs", "4", "--config", str(cfg), "--out", str(out), "--eval-episodes", "2",
               "--eval-duration", "0.5", "--quiet"])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    assert "residual+ppo" in capsys.readouterr().out
    for name in ("model.zip", "best_model.zip", "eval_curve.json", "config.json"):
        assert (out / name).is_file(), name
    curve = json.loads((out / "eval_curve.json").read_text())
    assert curve[0]["timesteps"] == 0 and len(curve) >= 2
    meta = read_metadata(out / "model.zip")
    assert meta["residual"]["bound"] == 0.3 and meta["extra"]["method"] == "residual+ppo"
    config = json.loads((out / "config.json").read_text())
    assert config["method"] == "residual+ppo" and config["hyperparams"]["n_groups"] == 2
    rc = main(["evaluate", "--policy", f"ppo:{out / 'model.zip'}", "--episodes", "1"])
    assert rc == 0
    assert "success_rate" in capsys.readouterr().out


def test_residual_eval_plants_are_the_nominal_and_randomised_ones():
    from agents.rl.callbacks import residual_eval_plants

    plants = residual_eval_plants(3, PendubotParams())
    assert plants[0] == PendubotParams() and len(set(plants)) == 4
    assert plants == residual_eval_plants(3, PendubotParams())
