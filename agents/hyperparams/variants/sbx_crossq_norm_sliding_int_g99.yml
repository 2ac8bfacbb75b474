# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int.yml (observations
# normalised, the sliding feature and the leaky error integral appended) with gamma 0.99 instead
# of 0.98: a horizon of 1 s (100 periods) instead of 0.5 s. An offset removed by the integral,
# and a phase error at the reference's frequency, pay off over more than half a second; the
# question is whether the short horizon is what leaves them.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_g99.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  gamma: 0.99  # ours: a 1-s horizon (PPO's gamma in ppo.yml; sbx_td3_gamma99.yml's change)
