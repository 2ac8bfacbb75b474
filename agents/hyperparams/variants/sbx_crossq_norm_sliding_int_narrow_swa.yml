# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int_narrow.yml (the
# sliding feature, the leaky error integral, the 0.03-rad tracking kernel) with the actor's
# weights averaged over the last quarter of the run (weight_average, agents/rl/weight_average.py).
# The narrow arm's held-out error swings up to 5.3x between evaluations over the last 0.2M
# env-steps, and its final model is one draw from that swing: the uniform average of the
# iterates (stochastic weight averaging) is evaluated, checkpointed and shipped instead. The
# learner itself trains as the narrow arm does.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_narrow_swa.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.03}  # ours: as sbx_crossq_norm_sliding_int_narrow.yml
  weight_average: {start: 0.75, every: 1000}  # ours: from 0.75M of the 1M env-steps (SWA's usual last quarter, Izmailov et al. 2018), one sample per 1000 env-steps (about 250 iterates, each about 125 actor updates after the one before: 63 vector steps of 4 gradient steps, policy_delay 2)
