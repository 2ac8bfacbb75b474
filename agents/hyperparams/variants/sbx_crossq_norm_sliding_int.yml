# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding.yml (observations
# normalised, the sliding feature appended) with the leaky error integral appended after the
# feature (agents/policies/integral_obs.py: leak time 5 s, half the 10-s training episode;
# clip 1 rad s). Half of CrossQ-sliding seed 0's nominal error is an offset (on the paper's
# start, its final model: mean -5.9e-3 rad within an RMS of 8.1e-3), the error an integral
# action removes; the question is whether the learner uses the integral to remove it.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: the sliding feature, then the error integral at its defaults (a frame is (obs, s, integral), the Zoo applying a list first to last)
