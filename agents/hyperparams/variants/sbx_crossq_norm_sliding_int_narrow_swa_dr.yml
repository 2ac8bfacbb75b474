# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the domain-randomisation study (docs/rl.md, "Domain randomisation"):
# sbx_crossq_norm_sliding_int_narrow_swa.yml (the pure-RL agent whose final models are the
# most precise and most stable measured: 1.00 nominal on every seed, 0.93-0.97 on the
# perturbed plants, but 0.53-0.62 on the other references, trained on the nominal plant and
# reference only) trained with ppo_dr.yml's randomisation of the plant and the reference, and
# its sliding feature designed for each episode's reference frequency (episode_alpha, as
# ppo_dr_sliding.yml's). The question: does training on the references it fails lift its
# reference success to the 0.8 that PPO under the same randomisation does not reach, and
# what does it cost in nominal precision? Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_narrow_swa_dr.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [{agents.policies.sliding_obs.SlidingVariableObservation: {episode_alpha: true}}, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: the sliding feature of the episode's reference frequency (as ppo_dr_sliding.yml), then the leaky error integral (as sbx_crossq_norm_sliding_int.yml)
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.03}  # ours: as sbx_crossq_norm_sliding_int_narrow.yml
  weight_average: {start: 0.75, every: 1000}  # ours: as sbx_crossq_norm_sliding_int_narrow_swa.yml
  domain_randomization:  # ours: ppo_dr.yml's ranges (agents.rl.randomized_vec_env.DEFAULT_RANDOMIZATION), written out so that the grid's identity (sweep.json) holds them
    scale_ranges: {m1: [0.8, 1.2], m2: [0.8, 1.2], l1: [0.8, 1.2], l2: [0.8, 1.2], I1: [0.8, 1.6], I2: [0.8, 1.6]}  # ours: as ppo_dr.yml
    tied: {lc1: l1, lc2: l2}  # ours: as ppo_dr.yml
    value_ranges: {mu1: [0.0, 0.015], mu2: [0.0, 0.015]}  # ours: as ppo_dr.yml
    alpha: [0.15, 0.6]  # ours: as ppo_dr.yml
    amplitude: [0.5, 1.3]  # ours: as ppo_dr.yml
    groups: 8  # ours: as ppo_dr.yml (2 of the 16 envs per plant and reference)
    eval_plants: 4  # ours: as ppo_dr.yml
