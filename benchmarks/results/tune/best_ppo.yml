# ppo for PendubotTrack-v2: the best trial of pendubot tune study 'pendubot-ppo-PendubotTrack-v2'
# (trial 5 of 8). RL Zoo YAML: pendubot train --algo ppo --config THIS
# and python -m rl_zoo3.train --algo ppo --conf-file THIS both read it.
PendubotTrack-v2:
  n_timesteps: 3000000  # ours: the RL comparison measured 17/17 nominal successes on suite v1 after 3.0M env-steps (67 s on one core); its success was not kept at 4M, and the best held-out checkpoint is kept
  n_envs: 256  # ours: 256 batched envs (PendubotSB3VecEnv without per-step info), the RL comparison: 38-50k env-steps/s on one core
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: {norm_obs: true, norm_reward: true}  # Zoo InvertedDoublePendulumBulletEnv-v0 (normalize: true, obs and reward); the RL comparison: q1's mean is 1.35 and the velocities' standard deviation about 2, so the observation is not O(1)
  n_steps: 64  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  batch_size: 8192  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  gamma: 0.99  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  gae_lambda: 0.98  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  n_epochs: 10  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  ent_coef: 4.12277421891346e-06  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  learning_rate: 0.00097405125185842  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  clip_range: 0.2  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  max_grad_norm: 0.5  # SB3's default (0.5)
  vf_coef: 0.5  # SB3's default (0.5)
  policy_kwargs: "dict(log_std_init=-0.2701916124608199, ortho_init=True, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"  # ours: pendubot tune, study pendubot-ppo-PendubotTrack-v2, trial 5 (score 0.9973, 1015808 env-steps)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (the evaluation uses the env's default 30 s): more resets, more starting states per env-step
