# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml): the same
# hyperparameters, trained with domain randomisation. Overrides, read as `pendubot train --config`
# reads them (a Zoo YAML file keyed by env id: its --env entry is taken):
#   pendubot train --algo ppo --config agents/hyperparams/variants/ppo_dr.yml
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_dr.yml --seeds 0,1,2,3,4 --out DIR
# domain_randomization is ours (no Zoo key; the Zoo builds its envs with gym.make and cannot
# run the batched, randomised VecEnv of agents/rl/randomized_vec_env.py). The values below are
# agents.rl.randomized_vec_env.DEFAULT_RANDOMIZATION (what `domain_randomization: true` means),
# written out so that the grid's identity (sweep.json) holds the ranges. docs/rl.md, "Domain
# randomisation", says what is drawn, when, and what it costs.
PendubotTrack-v2:
  domain_randomization:  # ours: the package's option (no Zoo key), with the ranges below
    scale_ranges: {m1: [0.8, 1.2], m2: [0.8, 1.2], l1: [0.8, 1.2], l2: [0.8, 1.2], I1: [0.8, 1.6], I2: [0.8, 1.6]}  # ours: masses and link lengths +-20 %, inertias x[0.8, 1.6] as the residual agent's (agents/policies/residual.py, TRAIN_RANDOMIZATION): they hold suite v1's perturbed plants (masses x0.8 and x1.2, inertias x1.5)
    tied: {lc1: l1, lc2: l2}  # ours: each link's centre of mass moves with its length, as a scaled link's does (drawn on its own, l1 x0.8 with lc1 x1.2 would put it beyond the link's end, lc1 > l1); lc2 then spans x[0.8, 1.2], which holds suite v1's lc2 x1.1
    value_ranges: {mu1: [0.0, 0.015], mu2: [0.0, 0.015]}  # ours: viscous friction, N m s, as the residual agent's (TRAIN_RANDOMIZATION); the nominal model has none, so a factor cannot vary it; holds suite v1's 0.01
    alpha: [0.15, 0.6]  # ours: reference frequency, rad/s, the span of suite v1's reference category (0.15 and 0.6; the nominal 0.3 inside), as the residual agent's
    amplitude: [0.5, 1.3]  # ours: reference amplitude, rad, the span of suite v1's reference category (0.5 and 1.3; the nominal 1.0 inside), as the residual agent's
    groups: 8  # ours: 8 plants and references at a time (32 of the 256 envs each), drawn anew at every 10-s training episode's end, as the residual agent's n_groups (benchmarks/bench_residual.py measures the cost of a group)
    eval_plants: 4  # ours: held-out evaluation on the nominal plant and 4 randomised ones (8 starts each), so best_model.zip is chosen on perturbed plants too, as the residual agent's
