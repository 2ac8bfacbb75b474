# PPO for the residual agent over the expert (pendubot train --algo ppo --residual [BOUND]), in the
# RL Zoo's YAML dialect. The comment on each line is the value's source: "v2 entry" is
# agents/hyperparams/ppo.yml's PendubotTrack-v2 entry as it was until 2026-12-21, before it took
# pendubot tune's lr, minibatches, GAE, entropy and log_std_init (its own sources there); 'ours' marks a
# departure, with the reason. n_groups and eval_plants are ours (no Zoo key): the Zoo builds its envs
# with gym.make and cannot run the residual's batched, randomised VecEnv (agents/rl/randomized_vec_env.py).
PendubotTrack-v2:
  n_timesteps: 1000000  # ours: the residual starts as the expert (it need not learn to balance); 1M env-steps fit the 10-min budget per run that the RL methods were measured against, on one core (docs/rl.md, "Residual RL over the expert")
  n_envs: 256  # v2 entry (256 batched envs)
  n_groups: 8  # ours: 8 plants and references at a time (32 rows each); every group costs one expert call and one kernel call per step (benchmarks/bench_residual.py)
  residual_gate: 0.01  # ours: the residual acts off the sliding surface only (agents.policies.residual.surface_gate: none within abs(sigma) <= 0.01, the full bound beyond 0.02): the expert alone keeps abs(sigma) <= 2.4e-3 after its reaching phase on the nominal starts of suite v1, and without the gate seed 0 raised the nominal RMS from 2e-4 to 0.026 rad (docs/rl-experiments.md, "Residual RL over the expert")
  eval_plants: 4  # ours: held-out evaluation on the nominal plant and 4 randomised ones (8 starts each), so best_model.zip is chosen on perturbed plants too
  policy: MlpPolicy  # v2 entry
  normalize: {norm_obs: true, norm_reward: true}  # v2 entry (observations and rewards)
  n_steps: 64  # v2 entry (64 steps x 256 envs = 16384 transitions per rollout)
  batch_size: 4096  # v2 entry (a quarter of the rollout)
  gamma: 0.99  # v2 entry (a 1 s horizon at dt = 0.01, as long as a fall)
  gae_lambda: 0.95  # v2 entry
  n_epochs: 10  # v2 entry
  ent_coef: 0.0  # v2 entry
  learning_rate: 0.0003  # v2 entry (SB3's PPO default)
  clip_range: 0.2  # v2 entry
  max_grad_norm: 0.5  # v2 entry (SB3's default)
  vf_coef: 0.5  # v2 entry (SB3's default)
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=True, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"  # ours: log_std_init -1, a noise of 0.37 x the bound (0.18 N m at 0.5 N m) on top of the expert, which rejects matched torque noise of that size; the v2 entry's 64x64 tanh and orthogonal init (the last layer is then zeroed, agents.rl.residual_env.zero_init_residual)
  env_kwargs: {episode_duration: 3.0}  # ours: 3 s training episodes, also the block after which the plants and references are drawn anew: every failure of the expert on suite v1 is a fall within 1.1 s of the start (docs/rl-experiments.md, "Residual RL over the expert"), so a third of the data is that first second, and 1M env-steps see 104 plant/reference draws
