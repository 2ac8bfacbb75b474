"""Expert-guided learning on top of SB3 and torch: behaviour cloning, DAgger, replay pre-fill.

The ``imitation`` library does not install next to gymnasium 1.x and current SB3, so the
three pieces are written here, small and specific to ``PendubotTrack-v0``:

* :func:`collect_transitions` runs the super-twisting expert (or a learner labelled by the
  expert, for DAgger) on the batched env and records transitions in the env's units. Its
  ``action_noise`` perturbs the *executed* action while the label stays the expert's clean
  action (DART, Laskey et al. 2017), so the data covers states slightly off the expert's own
  trajectory.
* :func:`behaviour_clone` regresses the deterministic action of an SB3 policy on the
  expert's action (MSE), reaching the actor as the registry says
  (:data:`agents.algos.ACTOR_KINDS`): PPO's Gaussian mean, the squashed mean of SAC, TQC and
  CrossQ, TD3's actor (and its target); RecurrentPPO is not supported. For PPO it can also
  fit the value head to the discounted returns of the data, so that fine-tuning does not
  start with a random critic.
* :func:`dagger` alternates cloning and collecting on the learner's own states.
* :func:`prefill_replay_buffer` writes expert transitions into a SAC/TD3 replay buffer
  (any off-policy algorithm of the registry).

What a memoryless MLP cannot copy
---------------------------------
The expert's action depends on its super-twisting integral ``u1`` (the recurrent ``state``),
which the observation does not contain. On the sliding surface the integral settles to the
equivalent control, itself a function of the state, so an MLP of the observation can
approximate the expert there; during the reaching phase, or after a disturbance, the integral
carries history that the MLP has to guess. docs/rl.md reports what this costs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch as th
from numpy.typing import NDArray
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from agents.algos import AlgoSpec
from agents.policies.base import Policy
from agents.policies.obs_history import ObservationHistory
from agents.policies.sb3_models import deterministic_action, history_action, spec_of
from agents.rl.vec_env import PendubotSB3VecEnv
from controllers.manifold import PAPER_ALPHA
from controllers.policy import SuperTwistingExpert
from pendubot_env.params import PendubotParams
from pendubot_env.validation import check_int, check_positive

__all__ = [
    "BCConfig",
    "CloneFineTuneCallback",
    "RawObsPolicy",
    "Transitions",
    "behaviour_clone",
    "collect_transitions",
    "dagger",
    "make_bc_expert",
    "mc_value_targets",
    "prefill_replay_buffer",
]

F32 = NDArray[np.float32]


@dataclass(frozen=True)
class BCConfig:
    """Settings of behaviour cloning and DAgger (``agents/hyperparams/bc.yml`` holds them).

    Parameters
    ----------
    n_envs : int
        Parallel envs for data collection (batched env).
    steps_per_env : int
        Control steps per env and collection round (one round = ``n_envs * steps_per_env``
        transitions, the env-steps counted in the budget).
    action_noise : float
        Std of the Gaussian noise added to the executed normalised action (DART), >= 0.
    epochs : int
        Passes over the (aggregated) data per cloning round.
    batch_size : int
    learning_rate : float
        Adam step size of the regression (initial value with ``lr_decay``).
    lr_decay : bool
        Cosine decay of the step size to 0 over each cloning round.
    dagger_iterations : int
        Extra rounds collected with the learner acting and the expert labelling (0: plain BC).
    value_warmup : bool
        PPO only: also fit the value head to Monte Carlo returns of the data.
    log_std : float or None
        PPO only: set the Gaussian's log standard deviation after cloning (None: keep).
    critic_warmup_steps : int
        PPO fine-tuning only: RL env-steps during which only the value head learns (the
        actor's gradients are dropped), so that the critic is fitted to the clone's own
        returns on the RL reward before the first policy update (>= 0).
    finetune_learning_rate : float or None
        The RL algorithm's step size when it fine-tunes the clone (replaces the
        hyperparameters' ``learning_rate`` unless ``--config`` sets one; None: keep it).
    finetune_bc_coef : float
        PPO fine-tuning only: weight of an auxiliary behaviour-cloning loss (MSE of the
        deterministic action to the expert's labels on the BC/DAgger data) added to every
        PPO gradient step (DAPG-style, Rajeswaran et al. 2018), >= 0 (0: none).
    finetune_bc_anneal_steps : int
        RL env-steps over which ``finetune_bc_coef`` decays linearly to 0 (0: constant).
    freeze_normalization : bool
        Keep ``VecNormalize``'s statistics (observations: set from the expert data before
        cloning; returns: set from its returns) fixed while an RL algorithm fine-tunes the
        clone, so that its inputs and reward scale stay those it was cloned with.
    expert_manifold, expert_gains, expert_discretisation : str
        The expert to clone (:class:`controllers.policy.SuperTwistingExpert` options).
    """

    n_envs: int = 16
    steps_per_env: int = 2000
    action_noise: float = 0.1
    epochs: int = 30
    batch_size: int = 256
    learning_rate: float = 1e-3
    lr_decay: bool = True
    dagger_iterations: int = 0
    value_warmup: bool = True
    log_std: float | None = None
    critic_warmup_steps: int = 0
    finetune_learning_rate: float | None = None
    finetune_bc_coef: float = 0.0
    finetune_bc_anneal_steps: int = 0
    freeze_normalization: bool = True
    expert_manifold: str = "computed"
    expert_gains: str = "paper"
    expert_discretisation: str = "implicit"

    def __post_init__(self) -> None:
        check_int(self.n_envs, "n_envs")
        check_int(self.steps_per_env, "steps_per_env")
        check_positive(self.action_noise, "action_noise", strict=False)
        check_int(self.epochs, "epochs")
        check_int(self.batch_size, "batch_size")
        check_positive(self.learning_rate, "learning_rate")
        check_int(self.dagger_iterations, "dagger_iterations", minimum=0)
        if not isinstance(self.lr_decay, bool):
            raise TypeError(f"lr_decay must be a bool, got {self.lr_decay!r}")
        if not isinstance(self.value_warmup, bool):
            raise TypeError(f"value_warmup must be a bool, got {self.value_warmup!r}")
        check_int(self.critic_warmup_steps, "critic_warmup_steps", minimum=0)
        if self.finetune_learning_rate is not None:
            check_positive(self.finetune_learning_rate, "finetune_learning_rate")
        check_positive(self.finetune_bc_coef, "finetune_bc_coef", strict=False)
        check_int(self.finetune_bc_anneal_steps, "finetune_bc_anneal_steps", minimum=0)
        if not isinstance(self.freeze_normalization, bool):
            raise TypeError(
                f"freeze_normalization must be a bool, got {self.freeze_normalization!r}"
            )
        if self.log_std is not None and not math.isfinite(float(self.log_std)):
            raise ValueError(f"log_std must be finite or None, got {self.log_std}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BCConfig:
        """Build from a mapping; an unknown key is a ``ValueError`` naming it."""
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown BC option(s) {sorted(unknown)}; allowed: {sorted(known)}")
        return cls(**dict(data))


@dataclass(frozen=True)
class Transitions:
    """Recorded transitions, flattened over envs and time (``M`` rows).

    Attributes
    ----------
    obs, next_obs : ndarray, float32, shape (M, 6)
        Raw observations; ``next_obs`` is the terminal observation where ``dones``.
    actions : ndarray, float32, shape (M, 1)
        The executed normalised action (noisy, or the learner's in DAgger).
    labels : ndarray, float32, shape (M, 1)
        The expert's normalised action at ``obs`` (its integral threaded along the run).
    rewards : ndarray, float32, shape (M,)
    dones, timeouts : ndarray of bool, shape (M,)
        Episode ended; ended by the time limit only.
    env_steps : int
        Env steps spent collecting (= M).
    values : ndarray, float32, shape (M,)
        Monte Carlo value targets, filled by :func:`mc_value_targets` (empty otherwise).
    """

    obs: F32
    next_obs: F32
    actions: F32
    labels: F32
    rewards: F32
    dones: NDArray[np.bool_]
    timeouts: NDArray[np.bool_]
    env_steps: int
    n_envs: int
    values: F32 = field(default_factory=lambda: np.zeros(0, np.float32))

    def __len__(self) -> int:
        return int(self.obs.shape[0])

    def concat(self, other: Transitions) -> Transitions:
        """Both sets, ``self`` first (values are dropped)."""
        return Transitions(
            obs=np.concatenate([self.obs, other.obs]),
            next_obs=np.concatenate([self.next_obs, other.next_obs]),
            actions=np.concatenate([self.actions, other.actions]),
            labels=np.concatenate([self.labels, other.labels]),
            rewards=np.concatenate([self.rewards, other.rewards]),
            dones=np.concatenate([self.dones, other.dones]),
            timeouts=np.concatenate([self.timeouts, other.timeouts]),
            env_steps=self.env_steps + other.env_steps,
            n_envs=self.n_envs,
        )


def make_bc_expert(
    config: BCConfig, *, dt: float, tau_max: float, alpha: float = PAPER_ALPHA
) -> SuperTwistingExpert:
    """The expert that :func:`collect_transitions` labels with, for a given ``dt``/``tau_max``
    (and the reference frequency ``alpha`` it is designed for, rad/s: the training env's 0.3
    unless told another, as the regulators are told a condition's)."""
    return SuperTwistingExpert(
        PendubotParams(),
        alpha=alpha,
        manifold=config.expert_manifold,
        gains=config.expert_gains,
        discretisation=config.expert_discretisation,
        dt=dt,
        tau_max=tau_max,
    )


def collect_transitions(
    expert: Policy,
    *,
    n_envs: int,
    steps_per_env: int,
    seed: int,
    env_kwargs: Mapping[str, Any],
    action_noise: float = 0.0,
    learner: Policy | None = None,
    rng: np.random.Generator | None = None,
    wrap: Callable[[VecEnv], VecEnv] | None = None,
) -> Transitions:
    """Run ``n_envs`` episodes-with-autoreset for ``steps_per_env`` steps, labelled by ``expert``.

    Parameters
    ----------
    expert : Policy
        Labels every observation; its recurrent state (the super-twisting integral) is
        threaded along the actual run and reset at each episode start.
    n_envs, steps_per_env : int
    seed : int
        Seeds the sub-envs (``seed + i``, SB3's convention).
    env_kwargs : mapping
        Keyword arguments of the env (e.g. ``episode_duration``, ``dt``).
    action_noise : float
        Std of Gaussian noise added to the executed action, clipped to [-1, 1].
    learner : Policy, optional
        If given, the learner's deterministic action is executed (DAgger); else the expert's.
    rng : numpy.random.Generator, optional
        Noise source (default: ``numpy.random.default_rng(seed)``).
    wrap : callable, optional
        ``venv -> venv``: the observation wrappers the data go through (an observation
        history's inner wrappers,
        :meth:`agents.policies.obs_history.ObservationHistory.wrap_inner`), so that the
        recorded observations are the model's. The expert reads the first six columns of what
        they return; ``learner`` acts on all of them.
    """
    n_envs = check_int(n_envs, "n_envs")
    steps_per_env = check_int(steps_per_env, "steps_per_env")
    action_noise = check_positive(action_noise, "action_noise", strict=False)
    rng = np.random.default_rng(seed) if rng is None else rng
    venv: VecEnv = PendubotSB3VecEnv(n_envs, **dict(env_kwargs))
    venv.seed(int(seed))
    if wrap is not None:
        venv = wrap(venv)
    obs: F32 = np.asarray(venv.reset(), np.float32)
    shape = (steps_per_env, n_envs)
    o = np.empty((*shape, obs.shape[1]), np.float32)
    o2 = np.empty_like(o)
    act = np.empty((*shape, 1), np.float32)
    lab = np.empty_like(act)
    rew = np.empty(shape, np.float32)
    done = np.empty(shape, bool)
    tout = np.empty(shape, bool)
    state: Any = None
    starts = np.ones(n_envs, dtype=bool)
    for k in range(steps_per_env):
        label, state = expert.predict(obs, state=state, episode_start=starts, deterministic=True)
        label = np.asarray(label, np.float32).reshape(n_envs, 1)
        if learner is None:
            executed = label.copy()
        else:
            executed = np.asarray(learner.predict(obs, deterministic=True)[0], np.float32)
            executed = executed.reshape(n_envs, 1)
        noise = rng.normal(0.0, action_noise, executed.shape) if action_noise > 0.0 else 0.0
        executed = np.clip(executed + noise, -1.0, 1.0).astype(np.float32)
        step = venv.step(executed)
        next_obs: F32 = np.asarray(step[0], np.float32)
        r, d, infos = step[1], step[2], step[3]
        real_next = next_obs.copy()
        for i in np.flatnonzero(d):
            real_next[i] = infos[i]["terminal_observation"]
        o[k], o2[k], act[k], lab[k], rew[k], done[k] = obs, real_next, executed, label, r, d
        tout[k] = [bool(info.get("TimeLimit.truncated", False)) for info in infos]
        starts = d
        obs = next_obs

    # env-major order keeps each env's episodes contiguous (needed for returns)
    def flat(a: NDArray[Any]) -> NDArray[Any]:
        return np.ascontiguousarray(
            np.swapaxes(a, 0, 1).reshape(n_envs * steps_per_env, *a.shape[2:])
        )

    return Transitions(
        obs=flat(o),
        next_obs=flat(o2),
        actions=flat(act),
        labels=flat(lab),
        rewards=flat(rew),
        dones=flat(done),
        timeouts=flat(tout),
        env_steps=n_envs * steps_per_env,
        n_envs=n_envs,
    )


def mc_value_targets(data: Transitions, gamma: float, reward_scale: float = 1.0) -> F32:
    """Discounted returns ``G_t = r_t + gamma G_t+1`` of ``reward_scale * r``, per episode.

    Episodes are contiguous per env (the layout of :func:`collect_transitions`). Where an
    episode was cut by the time limit or by the end of the data, the tail is bootstrapped
    with ``r_last / (1 - gamma)``: the expert tracks at steady state, so its reward there is
    nearly constant.
    """
    gamma = float(gamma)
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma}")
    r = data.rewards.astype(np.float64) * reward_scale
    m = len(data)
    per_env = m // data.n_envs
    g = np.empty(m)
    for e in range(data.n_envs):
        lo, hi = e * per_env, (e + 1) * per_env
        for t in range(hi - 1, lo - 1, -1):
            if data.dones[t] and not data.timeouts[t]:
                g[t] = r[t]  # true termination: nothing after
            elif data.dones[t] or t == hi - 1:
                g[t] = r[t] / (1.0 - gamma)  # cut by time or data: stationary tail
            else:
                g[t] = r[t] + gamma * g[t + 1]
    return g.astype(np.float32)


def _bc_spec(model: BaseAlgorithm) -> AlgoSpec:
    """The registry entry of ``model``, checked to support behaviour cloning."""
    spec = spec_of(model)
    if not spec.supports_bc:
        raise TypeError(
            f"behaviour cloning does not support {spec.name} ({spec.actor} actor); "
            "it needs a memoryless actor (agents.algos.ACTOR_KINDS)"
        )
    return spec


def _predict_deterministic(model: BaseAlgorithm, obs: th.Tensor) -> th.Tensor:
    """The differentiable deterministic action of the policy, in normalised units, reached
    as the registry's actor kind says (:data:`agents.algos.ACTOR_KINDS`)."""
    kind = _bc_spec(model).actor
    if kind == "gaussian":
        policy: Any = model.policy
        return policy.get_distribution(obs).distribution.mean
    actor: Any = model.actor  # type: ignore[attr-defined]
    return actor(obs, deterministic=True) if kind == "squashed" else actor(obs)


def behaviour_clone(
    model: BaseAlgorithm,
    data: Transitions,
    *,
    epochs: int,
    batch_size: int,
    learning_rate: float,
    seed: int,
    normalize_obs: Any = None,
    value_targets: F32 | None = None,
    lr_decay: bool = False,
) -> dict[str, float]:
    """Regress the policy's deterministic action on ``data.labels`` (MSE, Adam).

    Parameters
    ----------
    model : BaseAlgorithm
        A memoryless algorithm of the registry, trained in place: PPO's whole policy (the
        value head only if ``value_targets``), the actor of SAC/TQC/CrossQ, TD3's actor
        (then copied into ``actor_target``).
    data : Transitions
    epochs, batch_size, learning_rate : int, int, float
    seed : int
        Seeds the minibatch order (``numpy.random.default_rng``).
    normalize_obs : callable, optional
        Maps raw observations to the policy's input (``VecNormalize.normalize_obs``).
    value_targets : ndarray, shape (M,), optional
        PPO only: value targets fitted jointly (MSE) by the value head.
    lr_decay : bool
        Cosine decay of the step size from ``learning_rate`` to 0 over all steps.

    Returns
    -------
    dict
        ``bc_mse``: mean squared action error over the last epoch (normalised action units,
        i.e. torque / tau_max, squared); ``bc_rmse``, its root; with value targets,
        ``value_mse``.
    """
    epochs = check_int(epochs, "epochs")
    batch_size = check_int(batch_size, "batch_size")
    learning_rate = check_positive(learning_rate, "learning_rate")
    obs_np = data.obs if normalize_obs is None else normalize_obs(data.obs)
    obs = th.as_tensor(np.asarray(obs_np, np.float32))
    labels = th.as_tensor(data.labels)
    fit_value = value_targets is not None
    kind = _bc_spec(model).actor
    if fit_value and kind != "gaussian":
        raise ValueError("value_targets are only supported for PPO (a Gaussian actor-critic)")
    vt = th.as_tensor(np.asarray(value_targets, np.float32)) if fit_value else None
    if kind == "gaussian":
        params = list(model.policy.parameters())
    else:
        params = list(model.actor.parameters())  # type: ignore[attr-defined]
    opt = th.optim.Adam(params, lr=learning_rate)
    rng = np.random.default_rng(seed)
    m = len(data)
    total = epochs * math.ceil(m / batch_size)
    sched = th.optim.lr_scheduler.CosineAnnealingLR(opt, total) if lr_decay else None
    model.policy.set_training_mode(True)
    bc_loss = v_loss = math.nan
    for _ in range(epochs):
        perm = rng.permutation(m)
        tot_bc = tot_v = 0.0
        for lo in range(0, m, batch_size):
            idx = th.as_tensor(perm[lo : lo + batch_size])
            pred = _predict_deterministic(model, obs[idx])
            loss = th.mean((pred - labels[idx]) ** 2)
            tot_bc += float(loss.detach()) * len(idx)
            if vt is not None:
                values = model.policy.predict_values(obs[idx]).reshape(-1)  # type: ignore[operator]
                vloss = th.mean((values - vt[idx]) ** 2)
                tot_v += float(vloss.detach()) * len(idx)
                loss = loss + vloss
            opt.zero_grad()
            loss.backward()
            opt.step()
            if sched is not None:
                sched.step()
        bc_loss, v_loss = tot_bc / m, tot_v / m
    model.policy.set_training_mode(False)
    if kind == "deterministic":  # TD3: the target actor starts as the cloned actor
        model.actor_target.load_state_dict(model.actor.state_dict())  # type: ignore[attr-defined]
    out = {"bc_mse": bc_loss, "bc_rmse": math.sqrt(bc_loss)}
    if fit_value:
        out["value_mse"] = v_loss
    return out


class RawObsPolicy:
    """An SB3 model behind ``predict`` on raw observations (DAgger's learner, the training's
    held-out evaluation), with the model's observation history (:mod:`agents.policies.obs_history`)
    rebuilt and carried in ``predict``'s state if it has one (``alpha``: the reference frequency
    of the evaluation's episodes, for a history that appends it)."""

    def __init__(
        self,
        model: BaseAlgorithm,
        normalize_obs: Any = None,
        *,
        history: ObservationHistory | None = None,
        alpha: float | None = None,
    ) -> None:
        self.model = model
        self.normalize_obs = normalize_obs
        self.history = history
        self.alpha = alpha
        self.recurrent = spec_of(model).actor == "recurrent"

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        if self.history is not None:
            return history_action(
                self.model,
                self.history,
                np.asarray(observation),
                state,
                episode_start,
                self.normalize_obs,
                deterministic,
                self.alpha,
            )
        obs = observation if self.normalize_obs is None else self.normalize_obs(observation)
        if self.recurrent:
            return self.model.predict(
                obs, state=state, episode_start=episode_start, deterministic=deterministic
            )
        if deterministic:
            return deterministic_action(self.model, np.asarray(obs, np.float32)), state
        action, _ = self.model.predict(obs, deterministic=False)
        return action, state


def dagger(
    model: BaseAlgorithm,
    config: BCConfig,
    *,
    seed: int,
    env_kwargs: Mapping[str, Any],
    vec_normalize: VecNormalize | None = None,
    gamma: float | None = None,
    wrap: Callable[[VecEnv], VecEnv] | None = None,
) -> tuple[Transitions, list[dict[str, float]]]:
    """Behaviour cloning (round 0) then ``config.dagger_iterations`` DAgger rounds.

    Round 0 collects with the expert acting (plus ``action_noise``); round ``i >= 1`` with the
    cloned policy acting and the expert labelling, then clones again on all data so far
    (Ross et al., 2011, with ``beta = 0`` after the first round). For PPO with
    ``value_warmup`` the value head is fitted to Monte Carlo returns (with the reward scale
    of ``vec_normalize`` if it normalises rewards; its return statistics are then set from
    the expert data). ``wrap``: the observation wrappers of the model's inputs, as
    :func:`collect_transitions` takes them. Returns the aggregated data and one log dict per
    round.
    """
    gaussian = _bc_spec(model).actor == "gaussian"
    env_kwargs = dict(env_kwargs)
    dt = float(env_kwargs.get("dt", 0.01))
    tau_max = float(env_kwargs.get("tau_max") or PendubotParams().tau_max)
    expert = make_bc_expert(config, dt=dt, tau_max=tau_max)
    norm = (
        vec_normalize.normalize_obs
        if vec_normalize is not None and vec_normalize.norm_obs
        else None
    )
    rng = np.random.default_rng(seed)
    data: Transitions | None = None
    logs: list[dict[str, float]] = []
    for it in range(config.dagger_iterations + 1):
        learner = None if it == 0 else RawObsPolicy(model, norm)
        new = collect_transitions(
            expert,
            n_envs=config.n_envs,
            steps_per_env=config.steps_per_env,
            seed=seed + 1000 * it,
            env_kwargs=env_kwargs,
            action_noise=config.action_noise,
            learner=learner,
            rng=rng,
            wrap=wrap,
        )
        data = new if data is None else data.concat(new)
        if it == 0 and norm is not None:
            assert vec_normalize is not None
            _set_obs_stats(vec_normalize, data)
        targets = None
        if gaussian and config.value_warmup:
            g = float(getattr(model, "gamma")) if gamma is None else gamma  # noqa: B009
            scale = 1.0
            if vec_normalize is not None and vec_normalize.norm_reward:
                scale = _set_return_stats(vec_normalize, data, g)
            targets = mc_value_targets(data, g, scale)
        log = behaviour_clone(
            model,
            data,
            epochs=config.epochs,
            batch_size=config.batch_size,
            learning_rate=config.learning_rate,
            seed=seed + it,
            normalize_obs=norm,
            value_targets=targets,
            lr_decay=config.lr_decay,
        )
        log["round"] = float(it)
        log["samples"] = float(len(data))
        logs.append(log)
    if gaussian and config.log_std is not None:
        with th.no_grad():
            log_std: Any = model.policy.log_std
            log_std.fill_(float(config.log_std))
    assert data is not None
    return data, logs


class CloneFineTuneCallback(BaseCallback):
    """PPO fine-tuning of a clone: a critic warm-up and an auxiliary cloning loss.

    Both act through a step pre-hook on the policy's optimizer
    (``torch.optim.Optimizer.register_step_pre_hook``), that is inside SB3's own PPO update,
    after its gradients and their clipping, without a copy of ``PPO.train``:

    * in the updates whose rollout ends within the first ``critic_warmup_steps`` RL
      env-steps (``model.num_timesteps <= critic_warmup_steps``) the actor's gradients (policy
      network, action head, ``log_std``) are dropped, so only the value head learns, on
      the clone's own returns;
    * after it, ``coef * MSE(mean action, expert label)`` on a minibatch of ``data`` is
      back-propagated into the same step (DAPG's auxiliary loss), ``coef`` decaying linearly
      from ``bc_coef`` to 0 over ``anneal_steps`` RL env-steps after the warm-up (0: constant).

    Parameters
    ----------
    data : Transitions
        The BC/DAgger data (expert labels).
    normalize_obs : callable or None
        The (frozen) observation normalisation of the training env.
    critic_warmup_steps, bc_coef, anneal_steps, batch_size, seed
        As in :class:`BCConfig` (``finetune_bc_*``); ``batch_size`` of the cloning minibatch.
    """

    def __init__(
        self,
        data: Transitions,
        normalize_obs: Any,
        *,
        critic_warmup_steps: int,
        bc_coef: float,
        anneal_steps: int,
        batch_size: int,
        seed: int,
    ) -> None:
        super().__init__(verbose=0)
        obs = data.obs if normalize_obs is None else normalize_obs(data.obs)
        self.obs = th.as_tensor(np.asarray(obs, np.float32))
        self.labels = th.as_tensor(data.labels)
        self.warmup = check_int(critic_warmup_steps, "critic_warmup_steps", minimum=0)
        self.bc_coef = check_positive(bc_coef, "bc_coef", strict=False)
        self.anneal = check_int(anneal_steps, "anneal_steps", minimum=0)
        self.batch_size = check_int(batch_size, "batch_size")
        self.rng = np.random.default_rng(seed)
        self.actor_steps = 0
        self.critic_steps = 0
        self._handle: Any = None

    def in_warmup(self, timesteps: int) -> bool:
        """Whether the update after ``timesteps`` RL env-steps trains the value head only
        (every update whose rollout ends within the first ``critic_warmup_steps``)."""
        return self.warmup > 0 and timesteps <= self.warmup

    def coef(self, timesteps: int) -> float:
        """The auxiliary loss's weight after ``timesteps`` RL env-steps (0 in the warm-up)."""
        if self.in_warmup(timesteps):
            return 0.0
        t = timesteps - self.warmup
        if self.anneal == 0:
            return self.bc_coef
        return self.bc_coef * max(0.0, 1.0 - t / self.anneal)

    def _actor_params(self) -> list[th.nn.Parameter]:
        policy: Any = self.model.policy
        return [
            *policy.mlp_extractor.policy_net.parameters(),
            *policy.action_net.parameters(),
            policy.log_std,
        ]

    def _pre_step(self, optimizer: Any, args: Any, kwargs: Any) -> None:
        n = int(self.model.num_timesteps)
        if self.in_warmup(n):
            for p in self._actor_params():
                p.grad = None  # Adam skips a parameter without a gradient
            self.critic_steps += 1
            return
        self.actor_steps += 1
        c = self.coef(n)
        if c <= 0.0:
            return
        idx = th.as_tensor(self.rng.integers(0, len(self.labels), self.batch_size))
        pred = _predict_deterministic(self.model, self.obs[idx])
        (c * th.mean((pred - self.labels[idx]) ** 2)).backward()

    def _on_training_start(self) -> None:
        if _bc_spec(self.model).actor != "gaussian":
            raise TypeError("CloneFineTuneCallback supports PPO (a Gaussian actor-critic)")
        self._handle = self.model.policy.optimizer.register_step_pre_hook(self._pre_step)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self._handle is not None:
            self._handle.remove()
            self._handle = None


def _set_obs_stats(venv: VecNormalize, data: Transitions) -> None:
    """Set ``venv.obs_rms`` from the expert data's observations, before any cloning.

    A fresh ``VecNormalize`` holds mean 0 and variance 1 until its first ``reset``, which
    ``learn`` makes: a policy cloned on those identity statistics would see other inputs from
    the first rollout on. Cloning on the data's own statistics (and keeping them fixed while
    fine-tuning, ``BCConfig.freeze_normalization``) gives the clone the inputs it is run on.
    """
    obs = data.obs.astype(np.float64)
    rms: Any = venv.obs_rms  # a RunningMeanStd for a Box observation space
    rms.mean = obs.mean(axis=0)
    rms.var = obs.var(axis=0)
    rms.count = float(len(obs))


def _set_return_stats(venv: VecNormalize, data: Transitions, gamma: float) -> float:
    """Set ``venv.ret_rms`` from the data's running discounted returns (as VecNormalize
    computes them) and return the reward scale ``1 / sqrt(var + epsilon)`` it implies."""
    per_env = len(data) // data.n_envs
    rets = np.empty(len(data))
    for e in range(data.n_envs):
        acc = 0.0
        for t in range(e * per_env, (e + 1) * per_env):
            acc = acc * gamma + float(data.rewards[t])
            rets[t] = acc
            if data.dones[t]:
                acc = 0.0
    venv.ret_rms.mean = np.array(rets.mean())
    venv.ret_rms.var = np.array(rets.var())
    venv.ret_rms.count = float(len(rets))
    return float(1.0 / np.sqrt(venv.ret_rms.var + venv.epsilon))


def prefill_replay_buffer(model: OffPolicyAlgorithm, data: Transitions) -> int:
    """Add ``data``'s transitions (executed actions) to the replay buffer of SAC/TD3.

    Timeouts are passed as ``TimeLimit.truncated`` so that SB3's
    ``handle_timeout_termination`` bootstraps them. Returns the number added.
    """
    if not spec_of(model).replay_buffer:
        raise TypeError(
            f"replay pre-fill needs an off-policy algorithm (SAC, TD3, TQC, CrossQ), "
            f"got {type(model).__name__}"
        )
    buf = model.replay_buffer
    if buf is None:
        raise ValueError("the model has no replay buffer yet (build it with _setup_model)")
    if buf.n_envs != 1:
        raise ValueError(f"replay pre-fill supports a model with n_envs = 1, got {buf.n_envs}")
    actions = model.policy.scale_action(data.actions)
    for t in range(len(data)):
        buf.add(
            data.obs[t : t + 1],
            data.next_obs[t : t + 1],
            actions[t : t + 1],
            data.rewards[t : t + 1],
            data.dones[t : t + 1],
            [{"TimeLimit.truncated": bool(data.timeouts[t])}],
        )
    return len(data)
