# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml) for the precision
# study (docs/rl.md, "Precision"): the same hyperparameters, with the super-twisting law's two
# terms appended to the observation (agents/policies/law_obs.py): the feature
# |sigma|^(1/2) sign(sigma) and the expert's integral u1 / tau_max, for the episode's alpha.
# With the feature alone (ppo_sliding.yml) PPO learnt a chattering switch 115x less precise
# than the expert; with both terms the expert's torque is -M1 s + u1, a linear function of the
# inputs. The question: is the law's state what limits RL's precision? No demonstrations and
# no expert action reach the learner, but the integral is the expert's own filter of the
# observations, so this is an expert-guided input, not pure RL. Overrides, read as
# `pendubot train --config`:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_law.yml --seeds 0,1,2,3,4 --out DIR
PendubotTrack-v2:
  env_wrapper: agents.policies.law_obs.SuperTwistingTermsObservation  # ours: the Zoo key, the Gymnasium wrapper's dotted name (pendubot train runs its vector form, VecSuperTwistingTerms); the terms are normalised with the rest of the observation by VecNormalize
