# A variant of SAC's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_sac.yml)
# for the domain-randomisation study (docs/rl.md, "Domain randomisation"):
# sbx_sac_norm_sliding.yml (observations normalised, the sliding feature appended), the SAC
# whose final models solve the nominal suite on every seed, trained with ppo_dr.yml's
# randomisation of the plant and the reference. The question: does the off-policy agent that
# tracks on perturbed plants as the expert does also generalise to other references when it
# trains on them? Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_sac --config sbx_sac=agents/hyperparams/variants/sbx_sac_norm_sliding_dr.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: sbx_sac_norm.yml's observation normalisation (rewards unscaled)
  env_wrapper: agents.policies.sliding_obs.SlidingVariableObservation  # ours: sbx_sac_norm_sliding.yml's feature (designed for alpha 0.3, the nominal plant)
  domain_randomization:  # ours: the package's option (no Zoo key), with the ranges below
    scale_ranges: {m1: [0.8, 1.2], m2: [0.8, 1.2], l1: [0.8, 1.2], l2: [0.8, 1.2], I1: [0.8, 1.6], I2: [0.8, 1.6]}  # ours: masses and link lengths +-20 %, inertias x[0.8, 1.6] as the residual agent's (agents/policies/residual.py, TRAIN_RANDOMIZATION): they hold suite v1's perturbed plants (masses x0.8 and x1.2, inertias x1.5)
    tied: {lc1: l1, lc2: l2}  # ours: each link's centre of mass moves with its length, as a scaled link's does (drawn on its own, l1 x0.8 with lc1 x1.2 would put it beyond the link's end, lc1 > l1); lc2 then spans x[0.8, 1.2], which holds suite v1's lc2 x1.1
    value_ranges: {mu1: [0.0, 0.015], mu2: [0.0, 0.015]}  # ours: viscous friction, N m s, as the residual agent's (TRAIN_RANDOMIZATION); the nominal model has none, so a factor cannot vary it; holds suite v1's 0.01
    alpha: [0.15, 0.6]  # ours: reference frequency, rad/s, the span of suite v1's reference category (0.15 and 0.6; the nominal 0.3 inside), as the residual agent's
    amplitude: [0.5, 1.3]  # ours: reference amplitude, rad, the span of suite v1's reference category (0.5 and 1.3; the nominal 1.0 inside), as the residual agent's
    groups: 8  # ours: 8 plants and references at a time (2 of the 16 envs each), drawn anew at every 10-s training episode's end, as the residual agent's n_groups (benchmarks/bench_residual.py measures the cost of a group)
    eval_plants: 4  # ours: held-out evaluation on the nominal plant and 4 randomised ones (8 starts each), so best_model.zip is chosen on perturbed plants too, as the residual agent's
