# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int_narrow_swa.yml
# with the actor's weights averaged over the second half of the run instead of the last
# quarter (weight_average start 0.5 instead of 0.75): about 500 iterates instead of 250. On
# the quarter's window the base arm's average was still falling at the end of every seed;
# this asks whether a wider window lowers the final error further or dilutes it with worse
# early iterates.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_narrow_swa50.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.03}  # ours: as sbx_crossq_norm_sliding_int_narrow.yml
  weight_average: {start: 0.5, every: 1000}  # ours: the second half of the 1M env-steps (about 500 iterates), one sample per 1000 env-steps as sbx_crossq_norm_sliding_int_narrow_swa.yml
