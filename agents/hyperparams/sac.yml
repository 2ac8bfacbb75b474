# SAC for PendubotTrack, in the RL Zoo's YAML dialect (rl_zoo3 hyperparams/sac.yml): read by
# `pendubot train --algo sac` and by `python -m rl_zoo3.train --algo sac --conf-file` this file.
# The comment on each line is the value's source. Zoo = DLR-RM/rl-baselines3-zoo hyperparams/sac.yml
# (commit c94924e); its InvertedDoublePendulumBulletEnv-v0 entry is the pybullet-defaults anchor.
# train_freq and gradient_steps count env-steps: with n_envs > 1, pendubot train divides train_freq
# by n_envs and scales gradient_steps so that gradient steps per transition stay the same (the Zoo
# counts vector steps; with n_envs 1, as here, the two agree).
PendubotTrack-v0:
  n_timesteps: 50000  # ours: the budget of benchmarks/rl_comparison.py (the Zoo's InvertedDoublePendulumBulletEnv-v0 uses 5e5)
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  learning_rate: 0.00073  # Zoo InvertedDoublePendulumBulletEnv-v0 (7.3e-4)
  buffer_size: 300000  # Zoo InvertedDoublePendulumBulletEnv-v0 (300000)
  batch_size: 256  # Zoo InvertedDoublePendulumBulletEnv-v0 (256)
  ent_coef: auto  # Zoo InvertedDoublePendulumBulletEnv-v0 (auto)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  tau: 0.02  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.02)
  train_freq: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  gradient_steps: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  learning_starts: 5000  # ours: 5000 instead of the Zoo's 10000, a tenth of the small budget
  use_sde: true  # Zoo InvertedDoublePendulumBulletEnv-v0 (True)
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[64, 64])"  # Zoo InvertedDoublePendulumBulletEnv-v0 for log_std_init -3; Zoo MountainCarContinuous-v0 for net_arch [64, 64] (ours: the pybullet 400x300 trains at 21 env-steps/s here against 95 for 64x64, measured with train_freq = gradient_steps = 8)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s)

PendubotTrack-v1:
  n_timesteps: 50000  # ours: the budget of benchmarks/rl_comparison.py (the Zoo's InvertedDoublePendulumBulletEnv-v0 uses 5e5)
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  learning_rate: 0.00073  # Zoo InvertedDoublePendulumBulletEnv-v0 (7.3e-4)
  buffer_size: 300000  # Zoo InvertedDoublePendulumBulletEnv-v0 (300000)
  batch_size: 256  # Zoo InvertedDoublePendulumBulletEnv-v0 (256)
  ent_coef: auto  # Zoo InvertedDoublePendulumBulletEnv-v0 (auto)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  tau: 0.02  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.02)
  train_freq: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  gradient_steps: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  learning_starts: 5000  # ours: 5000 instead of the Zoo's 10000, a tenth of the small budget
  use_sde: true  # Zoo InvertedDoublePendulumBulletEnv-v0 (True)
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[64, 64])"  # Zoo InvertedDoublePendulumBulletEnv-v0 for log_std_init -3; Zoo MountainCarContinuous-v0 for net_arch [64, 64] (ours: the pybullet 400x300 trains at 21 env-steps/s here against 95 for 64x64, measured with train_freq = gradient_steps = 8)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the reward is v1's (registration kwargs of PendubotTrack-v1)

# PendubotTrack-v2 (the tracking reward gated by the posture): v1's entry; the gate changes the reward only
PendubotTrack-v2:
  n_timesteps: 1000000  # Zoo: 1e6, the budget of its pybullet and MuJoCo continuous-control entries (its InvertedDoublePendulumBulletEnv-v0 SAC and TQC entries use 5e5, which the learning curve passes on the way); the off-policy standard budget of pendubot sweep (docs/sweep.md)
  n_envs: 16  # ours: 16 batched envs of the package's VecEnv, one vector step between updates (docs/rl.md, "Vectorised collection and the update-to-data ratio")
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  learning_rate: 0.00073  # Zoo InvertedDoublePendulumBulletEnv-v0 (7.3e-4)
  buffer_size: 300000  # Zoo InvertedDoublePendulumBulletEnv-v0 (300000)
  batch_size: 256  # Zoo InvertedDoublePendulumBulletEnv-v0 (256)
  ent_coef: auto  # Zoo InvertedDoublePendulumBulletEnv-v0 (auto)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  tau: 0.02  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.02)
  train_freq: 16  # ours: 16 env-steps (one vector step of the 16 envs) between updates; train_freq counts env-steps
  gradient_steps: 4  # ours: 4 gradient steps per 16 transitions, an update-to-data ratio of 0.25 instead of the Zoo's 1: 4-9x the env-steps per CPU second on SBX and 2-6x on SB3 (python -m benchmarks.bench_offpolicy; docs/rl.md), so that 1e6 env-steps fit a grid of 5 seeds
  learning_starts: 10000  # Zoo InvertedDoublePendulumBulletEnv-v0 (10000), 1 % of the budget
  use_sde: true  # Zoo InvertedDoublePendulumBulletEnv-v0 (True)
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[64, 64])"  # Zoo InvertedDoublePendulumBulletEnv-v0 for log_std_init -3; Zoo MountainCarContinuous-v0 for net_arch [64, 64] (ours: the pybullet 400x300 trains at 21 env-steps/s here against 95 for 64x64, measured with train_freq = gradient_steps = 8)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the reward is v1's (registration kwargs of PendubotTrack-v1)
