# A variant of SAC's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_sac.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_sac_norm_sliding.yml (observations
# normalised, the sliding feature appended) with the learning rate decayed linearly to 0 over
# the run, RL-Zoo's lin_X schedule, the polishing phase of the study: the lever that made
# PPO's final models as good as its best checkpoints (ppo.yml's lin_ learning rate; docs/rl.md,
# "Stable learning"). SAC-sliding's held-out error swings between evaluations (final models
# 0.0166 rad, best checkpoints 0.0106): the question is whether updates that shrink to 0 settle
# the final model at the precise end of that swing. Overrides, read as
# `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_sac --config sbx_sac=agents/hyperparams/variants/sbx_sac_norm_sliding_lin.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_sac_norm_sliding.yml
  env_wrapper: agents.policies.sliding_obs.SlidingVariableObservation  # ours: as sbx_sac_norm_sliding.yml
  learning_rate: lin_0.00073  # ours: the entry's 7.3e-4 (Zoo InvertedDoublePendulumBulletEnv-v0) as the initial value of RL-Zoo's linear schedule to 0, SB3's progress_remaining; SBX updates the actor's and the critics' rates at every update (the temperature's stays 7.3e-4)
