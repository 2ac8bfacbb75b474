# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int_narrow_swa50.yml
# (the actor's weights averaged over the second half of the run) with the observation
# normalisation frozen from the first sample of the average on (weight_average's
# freeze_normalization). Averaged over the second half, the held-out error of four seeds of
# five rose over the last 0.2M env-steps (from 3.5-4.7 mrad at 0.8M to 4.9-7.2 at 1M), while
# the statistics that normalise the actor's inputs went on moving: between 0.65M and 1M the
# standard deviations of the velocities and of the sliding feature fell by 11-13 % (seed 0).
# The early samples of the average were fitted to inputs scaled otherwise than those they are
# evaluated on. This asks whether one frozen scaling lets the wide window pay.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_narrow_swa50_frozen.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.03}  # ours: as sbx_crossq_norm_sliding_int_narrow.yml
  weight_average: {start: 0.5, every: 1000, freeze_normalization: true}  # ours: as sbx_crossq_norm_sliding_int_narrow_swa50.yml, the normalisation's statistics held from 0.5M env-steps on
