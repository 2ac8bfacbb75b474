# A variant of CrossQ's PendubotTrack-v2 entry on the SBX back-end (agents/hyperparams/sbx_crossq.yml)
# for the precision study (docs/rl.md, "Precision"): sbx_crossq_norm_sliding_int.yml (observations
# normalised, the sliding feature and the leaky error integral appended) trained three times as
# long, 3M env-steps instead of the standard 1M, nothing else changed (the replay buffer keeps
# the entry's last 300000 transitions). At 1M its held-out RMS was still falling (the median
# over the held-out starts, 5 seeds: 9-32 mrad near 0.4M, 4-9 mrad at 1M; each run's
# result.json curve), and the best checkpoints of four seeds of five were at 0.95M or later.
# The question: is the error the budget's?
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos sbx_crossq --config sbx_crossq=agents/hyperparams/variants/sbx_crossq_norm_sliding_int_3m.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  normalize: {norm_obs: true, norm_reward: false}  # ours: as sbx_crossq_norm_sliding_int.yml
  env_wrapper: [agents.policies.sliding_obs.SlidingVariableObservation, agents.policies.integral_obs.ErrorIntegralObservation]  # ours: as sbx_crossq_norm_sliding_int.yml
  n_timesteps: 3000000  # ours: three times the Zoo's 1e6 (the entry's budget)
