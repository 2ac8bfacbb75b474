# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml) for the precision
# study (docs/rl.md, "Precision"): the same hyperparameters with 256x256 policy and value
# networks instead of 64x64 (capacity). Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_big.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  policy_kwargs: "dict(log_std_init=-0.2701916124608199, ortho_init=True, net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh)"  # ours: the entry's policy_kwargs with net_arch 256x256 (the size of the Zoo's PPO entries for the pybullet locomotion envs, e.g. HalfCheetahBulletEnv-v0)
