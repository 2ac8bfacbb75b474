# PPO for PendubotTrack, in the RL Zoo's YAML dialect (rl_zoo3 hyperparams/ppo.yml): read by
# `pendubot train --algo ppo` and by `python -m rl_zoo3.train --algo ppo --conf-file` this file.
# The comment on each line is the value's source. Zoo = DLR-RM/rl-baselines3-zoo hyperparams/ppo.yml
# (commit 208b6fd); 'ours' marks a departure or a value the Zoo has no entry for, with the reason.
PendubotTrack-v0:
  n_timesteps: 300000  # ours: the budget of benchmarks/rl_comparison.py scale (the Zoo's InvertedDoublePendulumBulletEnv-v0 uses 2e6)
  n_envs: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: {norm_obs: false, norm_reward: true}  # Zoo InvertedDoublePendulumBulletEnv-v0 has normalize: true (obs and reward); ours: norm_obs off because the observation is six O(1) physical quantities with fixed bounds and behaviour cloning must see the same inputs as RL
  n_steps: 512  # Zoo HalfCheetahBulletEnv-v0 (pybullet-defaults, 512) instead of InvertedDoublePendulumBulletEnv-v0's 2048: more updates within a small budget
  batch_size: 128  # Zoo HalfCheetahBulletEnv-v0 (pybullet-defaults, 128)
  gamma: 0.99  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.99; a 1 s horizon at dt = 0.01)
  gae_lambda: 0.95  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.95)
  n_epochs: 10  # Zoo InvertedDoublePendulumBulletEnv-v0 (10)
  ent_coef: 0.0  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.0)
  learning_rate: 0.00025  # Zoo InvertedDoublePendulumBulletEnv-v0 (2.5e-4)
  clip_range: 0.2  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.2)
  max_grad_norm: 0.5  # Zoo HalfCheetahBulletEnv-v0 (0.5; also SB3's default)
  vf_coef: 0.5  # Zoo HalfCheetahBulletEnv-v0 (0.5; also SB3's default)
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=False, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"  # Zoo HalfCheetahBulletEnv-v0 (pybullet-defaults) for log_std_init -2 and ortho_init False, a small initial exploration noise for fine control; ours for net_arch and tanh, SB3's MlpPolicy defaults (ours: the Zoo's 256x256 ReLU is slower and not needed for a 6-d observation)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (the evaluation uses the env's default 30 s): more resets, more starting states per env-step

PendubotTrack-v1:
  n_timesteps: 3000000  # ours: the PPO runs that designed the v1 reward (v0's reward plus v1's two terms, added by wrappers; docs/rl-experiments.md, "PendubotTrack-v1") measured 17/17 nominal successes on suite v1 after 3.0M env-steps (67 s on one core); its success was not kept at 4M, and the best held-out checkpoint is kept
  n_envs: 256  # ours: 256 batched envs (PendubotSB3VecEnv without per-step info), 38-50k env-steps/s on one core in the runs that designed the v1 reward
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: {norm_obs: true, norm_reward: true}  # Zoo InvertedDoublePendulumBulletEnv-v0 (normalize: true, obs and reward); measured in the runs that designed the v1 reward: q1's mean is 1.35 and the velocities' standard deviation about 2, so the observation is not O(1)
  n_steps: 64  # ours: 64 steps x 256 envs = 16384 transitions per rollout (the set-up of the runs that designed the v1 reward)
  batch_size: 4096  # ours: 4096, a quarter of the rollout (the set-up of the runs that designed the v1 reward)
  gamma: 0.99  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.99; a 1 s horizon at dt = 0.01)
  gae_lambda: 0.95  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.95)
  n_epochs: 10  # Zoo InvertedDoublePendulumBulletEnv-v0 (10)
  ent_coef: 0.0  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.0)
  learning_rate: 0.0003  # SB3's PPO default (3e-4; the set-up of the runs that designed the v1 reward)
  clip_range: 0.2  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.2)
  max_grad_norm: 0.5  # SB3's default (0.5)
  vf_coef: 0.5  # SB3's default (0.5)
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=True, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"  # ours: log_std_init -1 (the set-up of the runs that designed the v1 reward: more initial exploration than v0's -2), orthogonal init (SB3's default), 64x64 tanh (SB3's MlpPolicy defaults)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (the evaluation uses the env's default 30 s): more resets, more starting states per env-step

# PendubotTrack-v2 (the tracking reward gated by the posture): v1's entry with pendubot tune's best trial for lr, minibatches, GAE, entropy and log_std_init (docs/rl.md, "The study behind the v2 default"); until 2026-12-21 it had lr 3e-4, batch_size 4096, GAE 0.95, ent_coef 0, log_std_init -2; since 2026-12-24 its learning rate decays linearly to 0 over 4.5M env-steps (the stability study: docs/rl.md, "Stable learning: annealing the v2 entry")
PendubotTrack-v2:
  n_timesteps: 4500000  # ours: the stability study (python -m benchmarks.ppo_variants --table v2-stable; docs/rl.md, "Stable learning: annealing the v2 entry"): with the learning rate decaying linearly to 0 over 4.5M env-steps the final model.zip succeeded on >= 0.9 of the nominal episodes on 4 of 4 seeds (1.00 / 1.00 / 0.94 / 1.00), against 1 of 3 for 3M at a constant rate (the entry until 2026-12-24)
  n_envs: 256  # ours: 256 batched envs (PendubotSB3VecEnv without per-step info), 38-50k env-steps/s on one core in the runs that designed the v1 reward
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: {norm_obs: true, norm_reward: true}  # Zoo InvertedDoublePendulumBulletEnv-v0 (normalize: true, obs and reward); measured in the runs that designed the v1 reward: q1's mean is 1.35 and the velocities' standard deviation about 2, so the observation is not O(1)
  n_steps: 64  # ours: 64 steps x 256 envs = 16384 transitions per rollout (the set-up of the runs that designed the v1 reward)
  batch_size: 8192  # ours: pendubot tune's best trial (benchmarks/tune_study.py: study pendubot-ppo-PendubotTrack-v2, sampler seed 0, trial 5); with it PPO succeeded on 17/17 nominal episodes on 3 of 3 seeds against 0.94 / 0.82 / 0.94 for the entry it replaced (docs/rl-experiments.md, table rl-v2-tuned): half the rollout, 2 minibatches
  gamma: 0.99  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.99; a 1 s horizon at dt = 0.01)
  gae_lambda: 0.98  # ours: pendubot tune's best trial (benchmarks/tune_study.py: study pendubot-ppo-PendubotTrack-v2, sampler seed 0, trial 5); with it PPO succeeded on 17/17 nominal episodes on 3 of 3 seeds against 0.94 / 0.82 / 0.94 for the entry it replaced (docs/rl-experiments.md, table rl-v2-tuned)
  n_epochs: 10  # Zoo InvertedDoublePendulumBulletEnv-v0 (10)
  ent_coef: 4.12277421891346e-06  # ours: pendubot tune's best trial (benchmarks/tune_study.py: study pendubot-ppo-PendubotTrack-v2, sampler seed 0, trial 5); with it PPO succeeded on 17/17 nominal episodes on 3 of 3 seeds against 0.94 / 0.82 / 0.94 for the entry it replaced (docs/rl-experiments.md, table rl-v2-tuned)
  learning_rate: lin_0.00097405125185842  # ours: pendubot tune's best trial for the initial value, decaying linearly to 0 (SB3's progress_remaining) by ours: the stability study (python -m benchmarks.ppo_variants --table v2-stable; docs/rl.md, "Stable learning: annealing the v2 entry"); the tuned value itself: (benchmarks/tune_study.py: study pendubot-ppo-PendubotTrack-v2, sampler seed 0, trial 5); with it PPO succeeded on 17/17 nominal episodes on 3 of 3 seeds against 0.94 / 0.82 / 0.94 for the entry it replaced (docs/rl-experiments.md, table rl-v2-tuned)
  clip_range: 0.2  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.2)
  max_grad_norm: 0.5  # SB3's default (0.5)
  vf_coef: 0.5  # SB3's default (0.5)
  policy_kwargs: "dict(log_std_init=-0.2701916124608199, ortho_init=True, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"  # ours: pendubot tune's best trial (benchmarks/tune_study.py: study pendubot-ppo-PendubotTrack-v2, sampler seed 0, trial 5); with it PPO succeeded on 17/17 nominal episodes on 3 of 3 seeds against 0.94 / 0.82 / 0.94 for the entry it replaced (docs/rl-experiments.md, table rl-v2-tuned) for log_std_init; orthogonal init (SB3's default), 64x64 tanh (SB3's MlpPolicy defaults)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (the evaluation uses the env's default 30 s): more resets, more starting states per env-step
