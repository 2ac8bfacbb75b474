# RecurrentPPO (sb3-contrib, the Zoo's ppo_lstm) for PendubotTrack, in the RL Zoo's YAML dialect
# (rl_zoo3 hyperparams/ppo_lstm.yml): read by `pendubot train --algo ppo_lstm` and by
# `python -m rl_zoo3.train --algo ppo_lstm --conf-file` this file. The comment on each line is the
# value's source. Zoo = rl_zoo3 2.9.2's hyperparams/ppo_lstm.yml, InvertedDoublePendulumBulletEnv-v0
# entry. The LSTM is there for memory: the expert's super-twisting integral is a state the
# observation does not hold (agents/rl/imitation.py). An LSTM step costs far more than an MLP's,
# so the batch is smaller than ppo.yml's 256 envs.
PendubotTrack-v0:
  n_timesteps: 300000  # ours: ppo.yml's v0 budget (the Zoo uses 2e6)
  n_envs: 8  # Zoo InvertedDoublePendulumBulletEnv-v0 (8)
  policy: MlpLstmPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: {norm_obs: false, norm_reward: true}  # Zoo InvertedDoublePendulumBulletEnv-v0 has normalize: true; ours: norm_obs off as ppo.yml's v0 entry
  n_steps: 512  # ours: ppo.yml's v0 value (the Zoo's 2048 gives few updates in a small budget)
  batch_size: 128  # ours: ppo.yml's v0 value (the Zoo's 64)
  gae_lambda: 0.95  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.95)
  gamma: 0.99  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.99)
  n_epochs: 10  # Zoo InvertedDoublePendulumBulletEnv-v0 (10)
  ent_coef: 0.0  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.0)
  learning_rate: 0.00025  # Zoo InvertedDoublePendulumBulletEnv-v0 (2.5e-4)
  clip_range: 0.2  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.2)
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=False, lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.Tanh)"  # ours: ppo.yml's v0 log_std_init and ortho_init; a 64-unit LSTM (sb3-contrib's default is 256) and one 64-unit tanh layer on top (ours: speed on one core)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (the evaluation uses the env's default 30 s)

PendubotTrack-v1:
  n_timesteps: 1000000  # ours: a third of ppo.yml's v1 budget (an LSTM step costs several MLP steps)
  n_envs: 64  # ours: 64 batched envs (PendubotSB3VecEnv), a quarter of ppo.yml's 256
  policy: MlpLstmPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: {norm_obs: true, norm_reward: true}  # Zoo InvertedDoublePendulumBulletEnv-v0 (normalize: true, obs and reward), as ppo.yml's v1 entry
  n_steps: 128  # ours: 128 steps x 64 envs = 8192 transitions per rollout
  batch_size: 2048  # ours: a quarter of the rollout (as ppo.yml's v1 entry)
  gae_lambda: 0.95  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.95)
  gamma: 0.99  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.99)
  n_epochs: 10  # Zoo InvertedDoublePendulumBulletEnv-v0 (10)
  ent_coef: 0.0  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.0)
  learning_rate: 0.0003  # SB3's PPO default (3e-4; ppo.yml's v1 value)
  clip_range: 0.2  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.2)
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=True, lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.Tanh)"  # ours: ppo.yml's v1 log_std_init and init; a 64-unit LSTM (sb3-contrib's default is 256) and one 64-unit tanh layer (ours: speed on one core)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (the evaluation uses the env's default 30 s)

# PendubotTrack-v2 (the tracking reward gated by the posture): v1's entry; the gate changes the reward only
PendubotTrack-v2:
  n_timesteps: 1000000  # ours: a third of ppo.yml's v1 budget (an LSTM step costs several MLP steps)
  n_envs: 64  # ours: 64 batched envs (PendubotSB3VecEnv), a quarter of ppo.yml's 256
  policy: MlpLstmPolicy  # Zoo InvertedDoublePendulumBulletEnv-v0
  normalize: {norm_obs: true, norm_reward: true}  # Zoo InvertedDoublePendulumBulletEnv-v0 (normalize: true, obs and reward), as ppo.yml's v1 entry
  n_steps: 128  # ours: 128 steps x 64 envs = 8192 transitions per rollout
  batch_size: 2048  # ours: a quarter of the rollout (as ppo.yml's v1 entry)
  gae_lambda: 0.95  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.95)
  gamma: 0.99  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.99)
  n_epochs: 10  # Zoo InvertedDoublePendulumBulletEnv-v0 (10)
  ent_coef: 0.0  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.0)
  learning_rate: 0.0003  # SB3's PPO default (3e-4; ppo.yml's v1 value)
  clip_range: 0.2  # Zoo InvertedDoublePendulumBulletEnv-v0 (0.2)
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=True, lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.Tanh)"  # ours: ppo.yml's v1 log_std_init and init; a 64-unit LSTM (sb3-contrib's default is 256) and one 64-unit tanh layer (ours: speed on one core)
  env_kwargs: {episode_duration: 10.0}  # ours: 10 s training episodes (the evaluation uses the env's default 30 s)
