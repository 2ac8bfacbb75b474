# CrossQ (sb3-contrib) for PendubotTrack, in the RL Zoo's YAML dialect (rl_zoo3
# hyperparams/crossq.yml): read by `pendubot train --algo crossq` and by
# `python -m rl_zoo3.train --algo crossq --conf-file` this file. The comment on each line is the
# value's source. Zoo = rl_zoo3 2.9.2's hyperparams/crossq.yml, which has no pybullet entry: its
# MountainCarContinuous-v0 entry (a small 1-d-action task with net_arch [64, 64]) is the anchor.
# CrossQ has no target network and uses batch renormalisation in its critic, so it trains with
# one gradient step per env-step and no tau. train_freq and gradient_steps count env-steps (see
# sac.yml).
PendubotTrack-v0:
  n_timesteps: 50000  # ours: the budget of sac.yml
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo MountainCarContinuous-v0
  normalize: false  # Zoo MountainCarContinuous-v0 (none)
  learning_rate: 0.0007  # Zoo MountainCarContinuous-v0 (7e-4)
  buffer_size: 300000  # ours: sac.yml's (the Zoo's 50000 is for a 5e4-step budget too, but ours keeps every transition of a longer run)
  gamma: 0.98  # ours: sac.yml's Zoo value (the Zoo's MountainCar 0.9999 is for a sparse goal reward)
  train_freq: 8  # Zoo MountainCarContinuous-v0 uses 32; ours: 8 as sac.yml, the same gradient steps per transition
  gradient_steps: 8  # ours: 8 (see train_freq)
  learning_starts: 5000  # ours: a tenth of the budget (as sac.yml)
  use_sde: true  # Zoo MountainCarContinuous-v0 (True)
  policy_delay: 2  # Zoo MountainCarContinuous-v0 (2)
  policy_kwargs: "dict(log_std_init=-1, net_arch=[64, 64])"  # Zoo MountainCarContinuous-v0 (log_std_init -1, net_arch [64, 64]; its use_expln left out, SB3's default)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s)

PendubotTrack-v1:
  n_timesteps: 50000  # ours: the budget of sac.yml
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo MountainCarContinuous-v0
  normalize: false  # Zoo MountainCarContinuous-v0 (none)
  learning_rate: 0.0007  # Zoo MountainCarContinuous-v0 (7e-4)
  buffer_size: 300000  # ours: sac.yml's (the Zoo's 50000 is for a 5e4-step budget too, but ours keeps every transition of a longer run)
  gamma: 0.98  # ours: sac.yml's Zoo value (the Zoo's MountainCar 0.9999 is for a sparse goal reward)
  train_freq: 8  # Zoo MountainCarContinuous-v0 uses 32; ours: 8 as sac.yml, the same gradient steps per transition
  gradient_steps: 8  # ours: 8 (see train_freq)
  learning_starts: 5000  # ours: a tenth of the budget (as sac.yml)
  use_sde: true  # Zoo MountainCarContinuous-v0 (True)
  policy_delay: 2  # Zoo MountainCarContinuous-v0 (2)
  policy_kwargs: "dict(log_std_init=-1, net_arch=[64, 64])"  # Zoo MountainCarContinuous-v0 (log_std_init -1, net_arch [64, 64]; its use_expln left out, SB3's default)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the reward is v1's (registration kwargs of PendubotTrack-v1)

# PendubotTrack-v2 (the tracking reward gated by the posture): v1's entry; the gate changes the reward only
PendubotTrack-v2:
  n_timesteps: 1000000  # Zoo: 1e6, the budget of its pybullet and MuJoCo continuous-control entries (its InvertedDoublePendulumBulletEnv-v0 SAC and TQC entries use 5e5, which the learning curve passes on the way); the off-policy standard budget of pendubot sweep (docs/sweep.md)
  n_envs: 16  # ours: 16 batched envs of the package's VecEnv, one vector step between updates (docs/rl.md, "Vectorised collection and the update-to-data ratio")
  policy: MlpPolicy  # Zoo MountainCarContinuous-v0
  normalize: false  # Zoo MountainCarContinuous-v0 (none)
  learning_rate: 0.0007  # Zoo MountainCarContinuous-v0 (7e-4)
  buffer_size: 300000  # ours: sac.yml's (the Zoo's 50000 is for a 5e4-step budget too, but ours keeps every transition of a longer run)
  gamma: 0.98  # ours: sac.yml's Zoo value (the Zoo's MountainCar 0.9999 is for a sparse goal reward)
  train_freq: 16  # ours: 16 env-steps (one vector step of the 16 envs) between updates; train_freq counts env-steps
  gradient_steps: 4  # ours: 4 gradient steps per 16 transitions, an update-to-data ratio of 0.25 instead of the Zoo's 1: 4-9x the env-steps per CPU second on SBX and 2-6x on SB3 (python -m benchmarks.bench_offpolicy; docs/rl.md), so that 1e6 env-steps fit a grid of 5 seeds
  learning_starts: 10000  # Zoo InvertedDoublePendulumBulletEnv-v0 (10000), 1 % of the budget
  use_sde: true  # Zoo MountainCarContinuous-v0 (True)
  policy_delay: 2  # Zoo MountainCarContinuous-v0 (2)
  policy_kwargs: "dict(log_std_init=-1, net_arch=[64, 64])"  # Zoo MountainCarContinuous-v0 (log_std_init -1, net_arch [64, 64]; its use_expln left out, SB3's default)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the reward is v1's (registration kwargs of PendubotTrack-v1)
