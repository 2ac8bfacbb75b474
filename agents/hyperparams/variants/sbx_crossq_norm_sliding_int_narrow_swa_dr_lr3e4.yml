# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the domain-randomisation study (docs/rl.md, "Domain randomisation"):
# sbx_crossq_norm_sliding_int_narrow_swa_dr.yml (the averaged narrow CrossQ under ppo_dr.yml's
# randomisation) with the learning rate 3e-4 instead of the entry's 7e-4. Under the
# randomisation that arm learned the task on some seeds by 0.35-0.6M env-steps (held-out
# success 0.70-0.95) and then lost it within 0.1-0.15M env-steps (0.00), on three seeds of
# five. SBX's CrossQ follows no learning-rate schedule, so a constant lower rate is the
# probe: does a smaller step keep what the learner found?
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_narrow_swa_dr_lr3e4.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [{agents.policies.sliding_obs.SlidingVariableObservation: {episode_alpha: true}}, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int_narrow_swa_dr.yml
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.03}  # ours: as sbx_crossq_norm_sliding_int_narrow.yml
  weight_average: {start: 0.75, every: 1000}  # ours: as sbx_crossq_norm_sliding_int_narrow_swa.yml
  learning_rate: 0.0003  # ours: 3e-4 (SB3's and SBX's SAC default) instead of the entry's 7e-4, for actor and critic alike
  domain_randomization:  # ours: as sbx_crossq_norm_sliding_int_narrow_swa_dr.yml (ppo_dr.yml's ranges)
    scale_ranges: {m1: [0.8, 1.2], m2: [0.8, 1.2], l1: [0.8, 1.2], l2: [0.8, 1.2], I1: [0.8, 1.6], I2: [0.8, 1.6]}  # ours: as ppo_dr.yml
    tied: {lc1: l1, lc2: l2}  # ours: as ppo_dr.yml
    value_ranges: {mu1: [0.0, 0.015], mu2: [0.0, 0.015]}  # ours: as ppo_dr.yml
    alpha: [0.15, 0.6]  # ours: as ppo_dr.yml
    amplitude: [0.5, 1.3]  # ours: as ppo_dr.yml
    groups: 8  # ours: as ppo_dr.yml (2 of the 16 envs per plant and reference)
    eval_plants: 4  # ours: as ppo_dr.yml
