# TD3 for PendubotTrack, in the RL Zoo's YAML dialect (rl_zoo3 hyperparams/td3.yml): read by
# `pendubot train --algo td3` and by `python -m rl_zoo3.train --algo td3 --conf-file` this file.
# The comment on each line is the value's source. Zoo = DLR-RM/rl-baselines3-zoo hyperparams/td3.yml
# (commit a02f4fb), InvertedDoublePendulumBulletEnv-v0 entry. train_freq and gradient_steps count
# env-steps (see sac.yml).
PendubotTrack-v0:
  n_timesteps: 50000  # ours: the budget of benchmarks/rl_comparison.py (the Zoo uses 1e6)
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  buffer_size: 200000  # Zoo InvertedDoublePendulumBulletEnv-v0 (200000)
  learning_starts: 5000  # ours: 5000 instead of the Zoo's 10000, a tenth of the small budget
  noise_type: normal  # Zoo InvertedDoublePendulumBulletEnv-v0 (normal)
  noise_std: 0.1  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.1)
  train_freq: 8  # ours: 8 steps; the Zoo's [1, episode] with gradient_steps -1 is the same one gradient step per env-step, done in smaller chunks (and the same as SAC's)
  gradient_steps: 8  # ours: 8 (see train_freq)
  learning_rate: 0.001  # Zoo InvertedDoublePendulumBulletEnv-v0 (1e-3)
  policy_kwargs: "dict(net_arch=[64, 64])"  # ours: net_arch [64, 64] instead of the Zoo's [400, 300] (20 against 176 env-steps/s here, measured with train_freq = gradient_steps = 8)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the Zoo's TimeFeatureWrapper is left out because SB3 bootstraps on the env's TimeLimit.truncated

PendubotTrack-v1:
  n_timesteps: 50000  # ours: the budget of benchmarks/rl_comparison.py (the Zoo uses 1e6)
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  buffer_size: 200000  # Zoo InvertedDoublePendulumBulletEnv-v0 (200000)
  learning_starts: 5000  # ours: 5000 instead of the Zoo's 10000, a tenth of the small budget
  noise_type: normal  # Zoo InvertedDoublePendulumBulletEnv-v0 (normal)
  noise_std: 0.1  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.1)
  train_freq: 8  # ours: 8 steps; the Zoo's [1, episode] with gradient_steps -1 is the same one gradient step per env-step, done in smaller chunks (and the same as SAC's)
  gradient_steps: 8  # ours: 8 (see train_freq)
  learning_rate: 0.001  # Zoo InvertedDoublePendulumBulletEnv-v0 (1e-3)
  policy_kwargs: "dict(net_arch=[64, 64])"  # ours: net_arch [64, 64] instead of the Zoo's [400, 300] (20 against 176 env-steps/s here, measured with train_freq = gradient_steps = 8)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the Zoo's TimeFeatureWrapper is left out because SB3 bootstraps on the env's TimeLimit.truncated; the reward is v1's (registration kwargs of PendubotTrack-v1)

# PendubotTrack-v2 (the tracking reward gated by the posture): v1's entry; the gate changes the reward only
PendubotTrack-v2:
  n_timesteps: 50000  # ours: the budget of benchmarks/rl_comparison.py (the Zoo uses 1e6)
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  buffer_size: 200000  # Zoo InvertedDoublePendulumBulletEnv-v0 (200000)
  learning_starts: 5000  # ours: 5000 instead of the Zoo's 10000, a tenth of the small budget
  noise_type: normal  # Zoo InvertedDoublePendulumBulletEnv-v0 (normal)
  noise_std: 0.1  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.1)
  train_freq: 8  # ours: 8 steps; the Zoo's [1, episode] with gradient_steps -1 is the same one gradient step per env-step, done in smaller chunks (and the same as SAC's)
  gradient_steps: 8  # ours: 8 (see train_freq)
  learning_rate: 0.001  # Zoo InvertedDoublePendulumBulletEnv-v0 (1e-3)
  policy_kwargs: "dict(net_arch=[64, 64])"  # ours: net_arch [64, 64] instead of the Zoo's [400, 300] (20 against 176 env-steps/s here, measured with train_freq = gradient_steps = 8)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the Zoo's TimeFeatureWrapper is left out because SB3 bootstraps on the env's TimeLimit.truncated; the reward is v1's (registration kwargs of PendubotTrack-v1)
