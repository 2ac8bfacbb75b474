# A variant of TD3's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_td3.yml)
# for the off-policy study (docs/rl.md, "Why the off-policy agents fall"): the same
# hyperparameters with the discount of PPO's entry, 0.99 (a horizon of 1 s at dt = 0.01)
# instead of the Zoo's 0.98 (0.5 s). The question: is half a second too short to see a fall
# coming, when most of the training episodes that end do so at link 1's bound (the whole arm
# falling over)? Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_td3 --config sbx_td3=agents/hyperparams/variants/sbx_td3_gamma99.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  gamma: 0.99  # ours: PPO's entry's discount (Zoo InvertedDoublePendulumBulletEnv-v0 for PPO, 0.99), a 1-s horizon instead of 0.5 s
