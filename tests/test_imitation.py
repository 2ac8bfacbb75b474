"""Behaviour cloning, DAgger, Monte Carlo value targets and replay pre-fill (tiny budgets)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO, TD3

import pendubot_env  # noqa: F401
from agents.policies.sb3_models import ALGOS, deterministic_action
from agents.rl.imitation import (
    BCConfig,
    CloneFineTuneCallback,
    Transitions,
    behaviour_clone,
    collect_transitions,
    dagger,
    make_bc_expert,
    mc_value_targets,
    prefill_replay_buffer,
)
from pendubot_env import ENV_ID

SHORT = {"episode_duration": 0.3}  # 30 steps: a few autoresets within a short collection


@pytest.fixture(scope="module")
def expert():
    return make_bc_expert(BCConfig(), dt=0.01, tau_max=4.0)


@pytest.fixture(scope="module")
def data(expert) -> Transitions:
    return collect_transitions(
        expert, n_envs=3, steps_per_env=70, seed=5, env_kwargs=SHORT, action_noise=0.0
    )


def test_transitions_follow_the_expert_and_the_env(expert, data):
    """Without noise the executed action is the expert's label; next_obs is the next row's
    obs except at episode ends, where it is the terminal observation; with 30-step episodes
    every env ends by the time limit at steps 30 and 60."""
    assert len(data) == 3 * 70 == data.env_steps
    np.testing.assert_array_equal(data.actions, data.labels)
    per_env = 70
    for e in range(3):
        rows = slice(e * per_env, (e + 1) * per_env)
        dones = np.flatnonzero(data.dones[rows])
        np.testing.assert_array_equal(dones, [29, 59])
        assert data.timeouts[rows][dones].all()
        cont = np.setdiff1d(np.arange(per_env - 1), dones)
        np.testing.assert_array_equal(data.next_obs[rows][cont], data.obs[rows][cont + 1])
    # the labels are the expert's actions along the env's own episode
    env = gym.make(ENV_ID, **SHORT)
    obs, _ = env.reset(seed=5)
    state = None
    start = np.ones(1, bool)
    for t in range(30):
        np.testing.assert_array_equal(obs, data.obs[t])
        action, state = expert.predict(obs[None], state=state, episode_start=start)
        start = np.zeros(1, bool)
        np.testing.assert_array_equal(action.reshape(1), data.labels[t])
        obs, *_ = env.step(action.reshape(1))


def test_action_noise_perturbs_the_executed_action_only(expert):
    d = collect_transitions(expert, n_envs=2, steps_per_env=20, seed=1, env_kwargs=SHORT,
                            action_noise=0.2)  # fmt: skip
    diff = d.actions - d.labels
    assert 0.1 < float(np.std(diff)) < 0.3  # the std of 40 N(0, 0.2) draws, clipping aside
    assert np.all(np.abs(d.actions) <= 1.0)


def _toy(rewards, dones, timeouts, n_envs=1) -> Transitions:
    m = len(rewards)
    z = np.zeros((m, 6), np.float32)
    a = np.zeros((m, 1), np.float32)
    return Transitions(z, z, a, a, np.asarray(rewards, np.float32), np.asarray(dones, bool),
                       np.asarray(timeouts, bool), m, n_envs)  # fmt: skip


def test_mc_value_targets_by_hand():
    g = 0.5
    # episode 1 terminates after 3 steps; episode 2 is cut by the time limit after 2
    d = _toy([1, 2, 4, 1, 2], [0, 0, 1, 0, 1], [0, 0, 0, 0, 1])
    v = mc_value_targets(d, g)
    tail = 2 / (1 - g)  # stationary tail of the truncated episode
    np.testing.assert_allclose(v, [1 + g * 2 + g * g * 4, 2 + g * 4, 4, 1 + g * tail, tail])
    # two envs are independent blocks; the end of the data is bootstrapped
    d2 = _toy([1, 1, 3, 3], [0, 0, 0, 0], [0, 0, 0, 0], n_envs=2)
    # scaled rewards 2, 2 | 6, 6; each block's last row gets its stationary tail r / (1 - g)
    np.testing.assert_allclose(mc_value_targets(d2, g, reward_scale=2.0), [4, 4, 12, 12])
    with pytest.raises(ValueError, match="gamma"):
        mc_value_targets(d, 1.0)


def _synthetic(n=512, seed=0) -> Transitions:
    rng = np.random.default_rng(seed)
    obs = rng.uniform(-1, 1, (n, 6)).astype(np.float32)
    labels = np.tanh(0.8 * obs[:, 1:2] - 0.5 * obs[:, 3:4]).astype(np.float32)
    return Transitions(obs, obs, labels, labels, np.zeros(n, np.float32), np.zeros(n, bool),
                       np.zeros(n, bool), n, 1)  # fmt: skip


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3", "tqc", "crossq"])
def test_behaviour_clone_fits_a_smooth_target(algo):
    """A smooth target that a 32x32 MLP can represent: 40 epochs of Adam must cut the
    action MSE at least tenfold from the untrained policy's (it typically drops ~100x)."""
    th.manual_seed(0)
    env = gym.make(ENV_ID)
    cls = ALGOS[algo]  # the registry's classes (sb3-contrib's TQC and CrossQ included)
    kw = {"n_steps": 16, "batch_size": 16} if algo == "ppo" else {"buffer_size": 10}
    model = cls("MlpPolicy", env, seed=0, device="cpu",
                policy_kwargs={"net_arch": [32, 32]}, **kw)  # fmt: skip
    data = _synthetic()
    before = float(np.mean((deterministic_action(model, data.obs) - data.labels) ** 2))
    log = behaviour_clone(model, data, epochs=40, batch_size=64, learning_rate=3e-3, seed=0)
    after = float(np.mean((deterministic_action(model, data.obs) - data.labels) ** 2))
    assert after < before / 10
    assert log["bc_mse"] == pytest.approx(log["bc_rmse"] ** 2)
    if algo == "td3":  # the target actor is the cloned actor
        for p, q in zip(model.actor.parameters(), model.actor_target.parameters(), strict=True):
            assert th.equal(p, q)


def test_value_warmup_fits_the_targets():
    env = gym.make(ENV_ID)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=0, device="cpu")
    data = _synthetic(256)
    targets = (2.0 + data.obs[:, 0]).astype(np.float32)
    log = behaviour_clone(model, data, epochs=30, batch_size=64, learning_rate=3e-3, seed=0,
                          value_targets=targets)  # fmt: skip
    assert log["value_mse"] < 0.05 * float(np.var(targets) + 4.0)
    with pytest.raises(ValueError, match="only supported for PPO"):
        td3 = TD3("MlpPolicy", env, buffer_size=10, seed=0, device="cpu")
        behaviour_clone(td3, data, epochs=1, batch_size=64, learning_rate=1e-3, seed=0,
                        value_targets=targets)  # fmt: skip


def test_dagger_aggregates_rounds():
    env = gym.make(ENV_ID)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8, 8]})  # fmt: skip
    cfg = BCConfig(n_envs=2, steps_per_env=20, epochs=1, dagger_iterations=1, log_std=-1.5)
    data, logs = dagger(model, cfg, seed=0, env_kwargs=SHORT)
    assert len(data) == 2 * 2 * 20
    assert [lg["samples"] for lg in logs] == [40.0, 80.0]
    assert th.allclose(model.policy.log_std, th.full_like(model.policy.log_std, -1.5))


@pytest.mark.parametrize("algo", ["sac", "td3", "tqc", "crossq"])
def test_prefill_writes_the_transitions(algo, data):
    env = gym.make(ENV_ID)
    cls = ALGOS[algo]
    model = cls("MlpPolicy", env, buffer_size=1000, seed=0, device="cpu")
    n = prefill_replay_buffer(model, data)
    buf = model.replay_buffer
    assert n == len(data) == buf.size()
    np.testing.assert_array_equal(buf.observations[:n, 0], data.obs)
    np.testing.assert_array_equal(buf.next_observations[:n, 0], data.next_obs)
    # SB3 stores actions in the policy's [-1, 1] scale (identity up to float rounding here)
    np.testing.assert_array_equal(buf.actions[:n, 0], model.policy.scale_action(data.actions))
    np.testing.assert_array_equal(buf.rewards[:n, 0], data.rewards)
    np.testing.assert_array_equal(buf.dones[:n, 0], data.dones)
    np.testing.assert_array_equal(buf.timeouts[:n, 0], data.timeouts)
    with pytest.raises(TypeError, match="off-policy"):
        prefill_replay_buffer(PPO("MlpPolicy", env, n_steps=16, batch_size=16), data)


def test_recurrent_ppo_is_refused_by_behaviour_cloning():
    env = gym.make(ENV_ID)
    model = ALGOS["ppo_lstm"]("MlpLstmPolicy", env, n_steps=16, batch_size=16, device="cpu")
    with pytest.raises(TypeError, match="does not support ppo_lstm"):
        behaviour_clone(model, _synthetic(64), epochs=1, batch_size=32, learning_rate=1e-3,
                        seed=0)  # fmt: skip


def test_bc_config_validation():
    with pytest.raises(ValueError, match="unknown BC option"):
        BCConfig.from_dict({"epochz": 3})
    with pytest.raises(ValueError, match="action_noise"):
        BCConfig(action_noise=-0.1)
    with pytest.raises(ValueError, match="n_envs"):
        BCConfig(n_envs=0)


def _ppo_and_labels(seed: int = 0, n_epochs: int = 2):
    env = gym.make(ENV_ID)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=n_epochs, seed=seed,
                learning_rate=3e-3, device="cpu", policy_kwargs={"net_arch": [16, 16]})  # fmt: skip
    return model, _synthetic(256)


def _actor_and_critic(model):
    p = model.policy
    actor = [*p.mlp_extractor.policy_net.parameters(), *p.action_net.parameters(), p.log_std]
    critic = [*p.mlp_extractor.value_net.parameters(), *p.value_net.parameters()]
    return [t.detach().clone() for t in actor], [t.detach().clone() for t in critic]


def test_critic_warmup_updates_the_value_head_only():
    """During the warm-up (96 env-steps = 3 PPO updates of 32) the actor's weights stay
    bit for bit those of the clone, while the value head learns; after it both move."""
    model, data = _ppo_and_labels()
    actor0, critic0 = _actor_and_critic(model)
    cb = CloneFineTuneCallback(data, None, critic_warmup_steps=96, bc_coef=0.0,
                               anneal_steps=0, batch_size=32, seed=0)  # fmt: skip
    model.learn(96, callback=cb)
    actor1, critic1 = _actor_and_critic(model)
    assert all(th.equal(a, b) for a, b in zip(actor0, actor1, strict=True))
    assert not all(th.equal(a, b) for a, b in zip(critic0, critic1, strict=True))
    assert cb.critic_steps == 3 * 2 and cb.actor_steps == 0  # 3 updates x 2 epochs x 1 batch
    model.learn(32, callback=cb, reset_num_timesteps=False)
    actor2, _ = _actor_and_critic(model)
    assert not all(th.equal(a, b) for a, b in zip(actor1, actor2, strict=True))
    assert cb.actor_steps == 2


def test_auxiliary_cloning_loss_pulls_the_actor_to_the_labels():
    """The same PPO run (seed, env, data) with and without the auxiliary loss: with weight
    100 the action MSE to the labels after 20 updates (80 Adam steps) is below a tenth of the
    run without it (PPO alone has no reason to fit these synthetic labels; measured: 0.0012
    against 0.47, a ratio of 0.003)."""

    def mse_after(coef: float) -> float:
        model, data = _ppo_and_labels(n_epochs=4)
        cb = CloneFineTuneCallback(data, None, critic_warmup_steps=0, bc_coef=coef,
                                   anneal_steps=0, batch_size=64, seed=0)  # fmt: skip
        model.learn(640, callback=cb)
        return float(np.mean((deterministic_action(model, data.obs) - data.labels) ** 2))

    assert mse_after(100.0) < 0.1 * mse_after(0.0)


def test_auxiliary_loss_weight_schedule():
    cb = CloneFineTuneCallback(_synthetic(8), None, critic_warmup_steps=100, bc_coef=2.0,
                               anneal_steps=400, batch_size=4, seed=0)  # fmt: skip
    assert [cb.coef(t) for t in (0, 100, 300, 500, 900)] == [0.0, 0.0, 1.0, 0.0, 0.0]
    assert cb.coef(101) == pytest.approx(2.0 * (1 - 1 / 400))
    const = CloneFineTuneCallback(_synthetic(8), None, critic_warmup_steps=0, bc_coef=2.0,
                                  anneal_steps=0, batch_size=4, seed=0)  # fmt: skip
    assert const.coef(10**6) == 2.0
    with pytest.raises(ValueError, match="critic_warmup_steps"):
        BCConfig(critic_warmup_steps=-1)
    with pytest.raises(ValueError, match="finetune_bc_coef"):
        BCConfig(finetune_bc_coef=-1.0)
