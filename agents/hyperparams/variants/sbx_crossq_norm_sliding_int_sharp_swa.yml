# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int_narrow_swa.yml
# with the tracking kernel three times narrower again, 0.01 rad instead of 0.03 (v2's default
# is 0.1). Weight averaging took the noise between iterates out of the narrow arm's final
# models; what is left is an error the iterates share, slow and at the reference's frequency,
# near 5 mrad. At 5 mrad against 2 mrad the 0.03-rad kernel pays 0.030 more per step, the
# 0.01-rad kernel 0.071 more: this asks whether a reward that pays more for the last
# milliradians buys them. The 0.5-rad wide kernel of v2 is unchanged, so a run far from the
# reference is still paid for coming closer.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_sharp_swa.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.01}  # ours: a 0.01-rad tracking kernel, a third of sbx_crossq_norm_sliding_int_narrow.yml's
  weight_average: {start: 0.75, every: 1000}  # ours: as sbx_crossq_norm_sliding_int_narrow_swa.yml
