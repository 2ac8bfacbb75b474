# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int.yml (observations
# normalised, the sliding feature and the leaky error integral appended) with the tracking
# kernel 0.03 rad instead of v2's 0.1 (ppo_narrow.yml's change, tried on PPO alone). At the
# arm's error of about 7e-3 rad the 0.1-rad kernel is nearly linear: an error of 2e-3 rad,
# the target, earns 0.016 more per step than 7e-3; with 0.03 rad the difference is 0.048,
# three times the signal against the critic's error. The task's scores (RMS, success) are
# the env's own, so they compare with the base's.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_narrow.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.03}  # ours: the entry's 10 s training episodes; tracking_scale 0.03 rad instead of v2's 0.1 (ppo_narrow.yml's value)
