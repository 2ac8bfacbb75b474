# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding.yml (observations
# normalised, the sliding feature appended) with the target entropy annealed over the second
# half of the run (entropy_anneal, agents/rl/exploration.py) from auto's -1 (a pre-squash
# standard deviation of about 0.09 of the torque range) to -5 (about 0.002). The question: is
# the exploration noise the critic is learned for, and the actor optimised under, what keeps
# the deterministic policy's error above 2e-3 rad? SBX's CrossQ does not follow a learning-rate
# schedule, so the polishing arm of SAC (sbx_sac_norm_sliding_lin.yml) has no CrossQ twin.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_ent.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding.yml
  env_wrapper: agents.policies.sliding_obs.SlidingVariableObservation  # ours: as sbx_crossq_norm_sliding.yml
  entropy_anneal: {start: 0.5, from_target_entropy: -1.0, final_target_entropy: -5.0}  # ours: from half-way, auto's -1 (one action) down to -5, 4 nats: a 55-fold smaller noise at the end
