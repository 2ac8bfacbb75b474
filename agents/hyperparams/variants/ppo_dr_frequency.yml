# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml): ppo_dr.yml's domain
# randomisation, with the episode's reference frequency alpha appended to the observation. The
# told-alpha arm of the domain-randomisation study: the regulators are built for each
# condition's alpha, while the env's observation holds the exosystem's state w but not alpha
# (agents/policies/frequency_obs.py). Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_dr_frequency.yml --seeds 0,1,2,3,4 --out DIR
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
  env_wrapper: agents.policies.frequency_obs.ReferenceFrequencyObservation  # the Zoo's key: the Gymnasium wrapper's dotted name (pendubot train runs its vector form, VecReferenceFrequency); alpha is normalised with the rest of the observation by VecNormalize
