# A variant of SAC's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_sac.yml)
# for the off-policy study (docs/rl.md, "Why the off-policy agents fall"): sbx_sac_norm.yml
# (observations normalised) with one more input, the feature |sigma|^(1/2) sign(sigma) of the
# expert's sliding variable (agents/policies/sliding_obs.py), the lever with which every PPO
# seed's final model solved the nominal suite (ppo_sliding.yml). Normalised SAC stays up but
# tracks at 0.05-0.11 rad; the question: does the law's shape as an input make it precise
# enough to succeed? No demonstrations: the feature is a function of the observation.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_sac --config sbx_sac=agents/hyperparams/variants/sbx_sac_norm_sliding.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: sbx_sac_norm.yml's observation normalisation (rewards unscaled), so that the feature is scaled with the rest of the observation
  env_wrapper: agents.policies.sliding_obs.SlidingVariableObservation  # ours: ppo_sliding.yml's Zoo key (pendubot train runs its vector form, VecSlidingVariable)
