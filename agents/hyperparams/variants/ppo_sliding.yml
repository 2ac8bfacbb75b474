# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml) for the precision
# study (docs/rl.md, "Precision"): the same hyperparameters, with the feature
# |sigma|^(1/2) sign(sigma) of the expert's sliding variable appended to the observation
# (agents/policies/sliding_obs.py). With it, behaviour cloning tracks 5x more precisely
# (python -m benchmarks.bc_plateau); the question: does the shape of the law that a smooth
# network cannot fit also limit pure RL? No demonstrations and no expert action: the
# feature is a function of the observation. Overrides, read as `pendubot train --config`:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_sliding.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  env_wrapper: agents.policies.sliding_obs.SlidingVariableObservation  # ours: the Zoo's key, the Gymnasium wrapper's dotted name (pendubot train runs its vector form, VecSlidingVariable); the feature is normalised with the rest of the observation by VecNormalize
