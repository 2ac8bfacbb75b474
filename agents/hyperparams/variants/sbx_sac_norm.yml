# A variant of SAC's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_sac.yml)
# for the off-policy study (docs/rl.md, "Why the off-policy agents fall"): the same
# hyperparameters with the observations normalised by a running mean and variance (SB3's
# VecNormalize, as PPO's entry does), rewards left as they are: the lever that lifted TD3
# (sbx_td3_norm.yml), tried on the algorithms the off-policy target names.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_sac --config sbx_sac=agents/hyperparams/variants/sbx_sac_norm.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: observation normalisation, as sbx_td3_norm.yml (PPO's entry normalises observations, Zoo InvertedDoublePendulumBulletEnv-v0 for PPO); rewards unscaled, so that the critic's targets are the entry's
