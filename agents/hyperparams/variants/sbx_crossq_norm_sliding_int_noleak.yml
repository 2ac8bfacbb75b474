# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int.yml (observations
# normalised, the sliding feature and the error integral appended) with the true integral,
# without a leak (agents/policies/integral_obs.py, leak_time null; clip 1 rad s as before).
# The leaky integral halved CrossQ-sliding's error but left its offset (benchmarks/error_anatomy.py:
# an offset share of 0.01-0.55 per seed); a leak of 5 s forgets an offset's history within
# a 10-s training episode. The question: does the true integral, the super-twisting law's own
# integral action, remove the offset?
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_noleak.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, {agents.policies.integral_obs.ErrorIntegralObservation: {leak_time: null}}]  # ours: sbx_crossq_norm_sliding_int.yml's wrappers, the integral without a leak
