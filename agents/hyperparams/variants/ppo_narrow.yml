# A variant of PPO's PendubotTrack-v2 entry (agents/hyperparams/ppo.yml) for the precision
# study (docs/rl.md, "Precision"): the same hyperparameters, trained with a tracking kernel
# three times narrower. Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos ppo --config ppo=agents/hyperparams/variants/ppo_narrow.yml --seeds 0,1,2 --out DIR
# Only the training env's reward changes; evaluation (held-out starts, the suite) keeps the
# env's own, so the scores compare with the entry's.
PendubotTrack-v2:
  env_kwargs: {episode_duration: 10.0, tracking_scale: 0.03}  # ours: the entry's 10 s training episodes; tracking_scale 0.03 rad instead of v2's 0.1, so that an error of 2e-2 rad (the entry's RMS) costs 49 % of the tracking term instead of 18 %
