# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm.yml (observations
# normalised) with the feature |sigma|^(1/2) sign(sigma) of the expert's sliding variable
# appended (agents/policies/sliding_obs.py), the change with which SAC solved the nominal suite
# on every seed (sbx_sac_norm_sliding.yml). The question: is SAC's precision with the feature
# (0.0166 rad) SAC's, or does another off-policy learner with the same input track closer?
# No demonstrations: the feature is a function of the observation.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: sbx_crossq_norm.yml's observation normalisation (rewards unscaled), so that the feature is scaled with the rest of the observation
  env_wrapper: agents.policies.sliding_obs.SlidingVariableObservation  # ours: sbx_sac_norm_sliding.yml's Zoo key (pendubot train runs its vector form, VecSlidingVariable)
