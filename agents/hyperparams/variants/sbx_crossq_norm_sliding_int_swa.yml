# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int.yml (the
# sliding feature and the leaky error integral, v2's 0.1-rad tracking kernel) with the actor's
# weights averaged over the last quarter of the run (weight_average, agents/rl/weight_average.py),
# as sbx_crossq_norm_sliding_int_narrow_swa.yml does for the narrow arm: whether averaging
# helps the final models of the base arm too. The learner trains as the base arm does.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_swa.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  weight_average: {start: 0.75, every: 1000}  # ours: as sbx_crossq_norm_sliding_int_narrow_swa.yml (the last quarter, one sample per 1000 env-steps)
