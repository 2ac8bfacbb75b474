# A variant of TD3's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_td3.yml)
# for the off-policy study (docs/rl.md, "Why the off-policy agents fall"): the same
# hyperparameters with the observations normalised by a running mean and variance (SB3's
# VecNormalize, as PPO's entry does), rewards left as they are. The question: do the raw
# observations' scales (angles in rad, velocities up to tens of rad/s, the reference) slow the
# critic? Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_td3 --config sbx_td3=agents/hyperparams/variants/sbx_td3_norm.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: observation normalisation, the first lever for off-policy (PPO's entry normalises observations, Zoo InvertedDoublePendulumBulletEnv-v0 for PPO); rewards unscaled, so that the critic's targets are the entry's
