# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml) for the precision
# study (docs/rl.md, "Precision"): the same hyperparameters with generalised state-dependent
# exploration (gSDE, Raffin et al. 2022) instead of independent Gaussian noise per step: the
# noise is a linear function of the policy's last hidden layer, with weights redrawn every 4
# steps, so it is smooth in time and shrinks where the features do. Overrides, read as
# `pendubot train --config` reads them:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_gsde.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  use_sde: true  # Zoo HalfCheetahBulletEnv-v0 (pybullet-defaults: True)
  sde_sample_freq: 4  # Zoo HalfCheetahBulletEnv-v0 (pybullet-defaults: 4)
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=True, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"  # ours: the entry's policy_kwargs with the Zoo's gSDE log_std_init -2 (HalfCheetahBulletEnv-v0, pybullet-defaults); with gSDE it is the log std of the noise weights on the 64 features, not of the action
