# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml): ppo_dr.yml's domain
# randomisation, with the feature |sigma|^(1/2) sign(sigma) of the sliding variable of the
# expert designed for each episode's reference frequency alpha appended to the observation
# (agents/policies/sliding_obs.py, episode_alpha). The feature designed for alpha 0.3 lifted
# PPO's nominal and plant success without randomisation (ppo_sliding.yml) but not its
# reference success; under reference randomisation the 0.3 design's surface is not zero on
# another reference's manifold, the episode's is. The question: does the law's shape, for the
# reference at hand, buy the generalisation that memory (ppo_dr_stack.yml) and a told alpha
# (ppo_dr_frequency.yml) did not? No demonstrations: the feature is a function of the
# observation and alpha, which the regulators are told too. Overrides, read as
# `pendubot train --config` reads them:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_dr_sliding.yml --seeds 0,1,2,3,4 --out DIR
# docs/rl.md, "Domain randomisation", has the results.
PendubotTrack-v2:
  domain_randomization:  # ours: ppo_dr.yml's ranges (agents.rl.randomized_vec_env.DEFAULT_RANDOMIZATION), written out so that the grid's identity (sweep.json) holds them
    scale_ranges: {m1: [0.8, 1.2], m2: [0.8, 1.2], l1: [0.8, 1.2], l2: [0.8, 1.2], I1: [0.8, 1.6], I2: [0.8, 1.6]}  # ours: as ppo_dr.yml
    tied: {lc1: l1, lc2: l2}  # ours: as ppo_dr.yml
    value_ranges: {mu1: [0.0, 0.015], mu2: [0.0, 0.015]}  # ours: as ppo_dr.yml
    alpha: [0.15, 0.6]  # ours: as ppo_dr.yml
    amplitude: [0.5, 1.3]  # ours: as ppo_dr.yml
    groups: 8  # ours: as ppo_dr.yml
    eval_plants: 4  # ours: as ppo_dr.yml
  env_wrapper: [{agents.policies.sliding_obs.SlidingVariableObservation: {episode_alpha: true}}]  # ours: the Zoo key in its form with keyword arguments (pendubot train runs the vector form, VecSlidingVariable); the feature is normalised with the rest of the observation by VecNormalize
