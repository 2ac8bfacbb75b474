# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml) for the precision
# study (docs/rl.md, "Precision"): the same hyperparameters, with the exploration noise annealed
# in the second half of training (agents/rl/exploration.py). The entry's PPO learns its log std
# down from -0.27 to about -1.8 (a torque noise of 0.66 N m) while its learning rate decays to
# 0; starting lower (ppo_lowstd.yml, -2) cost the early learning. Here the first half is the
# entry's, and from half-way the log std is set from -1.5 to -3.5 (0.12 N m) at the end.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_anneal.yml --seeds 0,1,2 --out DIR
PendubotTrack-v2:
  exploration_anneal: {start: 0.5, from_log_std: -1.5, final_log_std: -3.5}  # ours: from half-way (lr at half its initial value), -1.5 (near what the entry has learned by then) to -3.5 (a std of 0.03 of the action range, 0.12 N m)
