# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int.yml (observations
# normalised, the sliding feature and the leaky error integral appended) with actor and critic
# four times as wide, 256 units per hidden layer instead of 64. 256 x 256 is SBX's and SB3's
# default actor for SAC-family learners, and the width of the actor in the CrossQ paper
# (Bhatt et al., ICLR 2024), whose critic is wider still. The question: is the remaining
# error (slow, at the reference's frequency: benchmarks/error_anatomy.py) a limit of the
# 64 x 64 networks' accuracy?
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_wide.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  policy_kwargs: "dict(net_arch=[256, 256])"  # ours: 256 units per layer for actor and critic (SBX's SAC default actor; the entry's 64 is Zoo MountainCarContinuous-v0's)
