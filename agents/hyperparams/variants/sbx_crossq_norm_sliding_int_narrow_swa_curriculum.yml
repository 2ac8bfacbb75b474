# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int_narrow_swa.yml
# (the 0.03-rad tracking kernel, the actor averaged over the last quarter) with a tolerance
# curriculum (tolerance_curriculum, agents/rl/curriculum.py): the kernel stays 0.03 rad while
# the policy learns to balance and track (the narrow arm's held-out success reaches 1.0 between
# 0.25M and 0.45M env-steps), then narrows linearly to 0.01 rad at the end. The 0.01-rad
# kernel from the start learned slower and was still improving at 1M
# (sbx_crossq_norm_sliding_int_sharp_swa.yml); the question: does it sharpen the final error
# once the policy tracks?
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_narrow_swa_curriculum.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.03}  # ours: as sbx_crossq_norm_sliding_int_narrow.yml
  weight_average: {start: 0.75, every: 1000}  # ours: as sbx_crossq_norm_sliding_int_narrow_swa.yml
  tolerance_curriculum: {start: 0.4, from_tracking_scale: 0.03, final_tracking_scale: 0.01}  # ours: 0.03 rad (the env_kwargs') up to 0.4M env-steps, once the narrow arm tracks on every seed, then linearly to the sharp arm's 0.01 rad at 1M
