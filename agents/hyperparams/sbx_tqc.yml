# TQC on the SBX back-end (sbx-rl, JAX) for PendubotTrack, in the RL Zoo's YAML dialect:
# read by `pendubot train --algo sbx_tqc`, and by the Zoo under SBX (SBX's train_sbx.py puts
# sbx.TQC into rl_zoo3.ALGOS) as `--algo tqc --conf-file` this file. The values and their
# sources are tqc.yml's (its SB3 twin), but where SBX does not implement one, and each such
# line says so: SBX's actors have no gSDE (use_sde false) and no log_std_init (their log std is
# an output of the network).
# Vectorised collection and the update-to-data ratio (docs/rl.md): n_envs envs step together;
# train_freq and gradient_steps count env-steps, so UTD = gradient_steps / train_freq
# gradient steps per transition (here 8 / 8 = 1) for any n_envs (pendubot train converts them
# to vector steps, agents.rl.config.vec_train_schedule). benchmarks/bench_offpolicy.py measures
# n_envs 1 / UTD 1 and n_envs 16 / UTD 0.25 (--n-envs 16 with train_freq 16, gradient_steps 4).
PendubotTrack-v0:
  n_timesteps: 50000  # ours: the budget of sac.yml (the Zoo's InvertedDoublePendulumBulletEnv-v0 uses 5e5)
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  learning_rate: 0.00073  # Zoo InvertedDoublePendulumBulletEnv-v0 (7.3e-4)
  buffer_size: 300000  # Zoo InvertedDoublePendulumBulletEnv-v0 (300000)
  batch_size: 256  # Zoo InvertedDoublePendulumBulletEnv-v0 (256)
  ent_coef: auto  # Zoo InvertedDoublePendulumBulletEnv-v0 (auto)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  train_freq: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  gradient_steps: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  learning_starts: 5000  # ours: 5000 instead of the Zoo's 10000, a tenth of the small budget (as sac.yml)
  use_sde: false  # ours: SBX's TQC has no gSDE (tqc.yml: true, Zoo InvertedDoublePendulumBulletEnv-v0 (True))
  policy_kwargs: "dict(net_arch=[64, 64])"  # ours: tqc.yml's without log_std_init=-3.0, which SBX's actor does not use; tqc.yml: Zoo InvertedDoublePendulumBulletEnv-v0 for log_std_init -3; ours: net_arch [64, 64] as sac.yml (the Zoo's default 256x256 critics, five of them, are slow on one core)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s)

PendubotTrack-v1:
  n_timesteps: 50000  # ours: the budget of sac.yml (the Zoo's InvertedDoublePendulumBulletEnv-v0 uses 5e5)
  n_envs: 1  # Zoo (no n_envs: 1)
  policy: MlpPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: false  # Zoo InvertedDoublePendulumBulletEnv-v0 (none)
  learning_rate: 0.00073  # Zoo InvertedDoublePendulumBulletEnv-v0 (7.3e-4)
  buffer_size: 300000  # Zoo InvertedDoublePendulumBulletEnv-v0 (300000)
  batch_size: 256  # Zoo InvertedDoublePendulumBulletEnv-v0 (256)
  ent_coef: auto  # Zoo InvertedDoublePendulumBulletEnv-v0 (auto)
  gamma: 0.98  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.98)
  train_freq: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  gradient_steps: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  learning_starts: 5000  # ours: 5000 instead of the Zoo's 10000, a tenth of the small budget (as sac.yml)
  use_sde: false  # ours: SBX's TQC has no gSDE (tqc.yml: true, Zoo InvertedDoublePendulumBulletEnv-v0 (True))
  policy_kwargs: "dict(net_arch=[64, 64])"  # ours: tqc.yml's without log_std_init=-3.0, which SBX's actor does not use; tqc.yml: Zoo InvertedDoublePendulumBulletEnv-v0 for log_std_init -3; ours: net_arch [64, 64] as sac.yml (the Zoo's default 256x256 critics, five of them, are slow on one core)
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
  train_freq: 16  # ours: 16 env-steps (one vector step of the 16 envs) between updates; train_freq counts env-steps
  gradient_steps: 4  # ours: 4 gradient steps per 16 transitions, an update-to-data ratio of 0.25 instead of the Zoo's 1: 4-9x the env-steps per CPU second on SBX and 2-6x on SB3 (python -m benchmarks.bench_offpolicy; docs/rl.md), so that 1e6 env-steps fit a grid of 5 seeds
  learning_starts: 10000  # Zoo InvertedDoublePendulumBulletEnv-v0 (10000), 1 % of the budget
  use_sde: false  # ours: SBX's TQC has no gSDE (tqc.yml: true, Zoo InvertedDoublePendulumBulletEnv-v0 (True))
  policy_kwargs: "dict(net_arch=[64, 64])"  # ours: tqc.yml's without log_std_init=-3.0, which SBX's actor does not use; tqc.yml: Zoo InvertedDoublePendulumBulletEnv-v0 for log_std_init -3; ours: net_arch [64, 64] as sac.yml (the Zoo's default 256x256 critics, five of them, are slow on one core)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (evaluation: the default 30 s); the reward is v1's (registration kwargs of PendubotTrack-v1)
