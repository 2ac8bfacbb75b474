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
  n_timesteps: 1000000  # Zoo: 1e6, the budget of its pybullet and MuJoCo continuous-control entries (its InvertedDoublePendulumBulletEnv-v0 SAC and TQC entries use 5e5, which the learning curve passes on the way); the off-policy standard budget of pendubot sweep (docs/sweep.md)
  n_envs: 16  # ours: 16 batched envs of the package's VecEnv, one vector step between updates (docs/rl.md, "Vectorised collection and the update-to-data ratio")
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  buffer_size: 200000  # Zoo InvertedDoublePendulumBulletEnv-v0 (200000)
  learning_starts: 10000  # Zoo InvertedDoublePendulumBulletEnv-v0 (10000), 1 % of the budget
  noise_type: normal  # Zoo InvertedDoublePendulumBulletEnv-v0 (normal)
  noise_std: 0.1  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.1)
  train_freq: 16  # ours: 16 env-steps (one vector step of the 16 envs) between updates; train_freq counts env-steps
  gradient_steps: 4  # ours: 4 gradient steps per 16 transitions, an update-to-data ratio of 0.25 instead of the Zoo's 1: 4-9x the env-steps per CPU second on SBX and 2-6x on SB3 (python -m benchmarks.bench_offpolicy; docs/rl.md), so that 1e6 env-steps fit a grid of 5 seeds
  learning_rate: 0.001  # Zoo InvertedDoublePendulumBulletEnv-v0 (1e-3)
  policy_kwargs: "dict(net_arch=[64, 64])"  # ours: net_arch [64, 64] instead of the Zoo's [400, 300] (20 against 176 env-steps/s here, measured with train_freq = gradient_steps = 8)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the Zoo's TimeFeatureWrapper is left out because SB3 bootstraps on the env's TimeLimit.truncated; the reward is v1's (registration kwargs of PendubotTrack-v1)
