# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml) for the precision
# study (docs/rl.md, "Precision"): the same hyperparameters with a lower initial exploration
# noise, log_std_init -2 (a standard deviation of 0.14 of the action range) instead of the
# tuned -0.27 (0.76). Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_lowstd.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=True, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"  # ours: the entry's policy_kwargs with log_std_init -2 (the Zoo's PPO entries for the pybullet locomotion envs, e.g. HalfCheetahBulletEnv-v0, use -2; the question is whether sampling noise limits the precision)
