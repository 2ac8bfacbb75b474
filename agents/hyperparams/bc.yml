# Behaviour cloning / DAgger / replay pre-fill settings (agents.rl.imitation.BCConfig), read by
# `pendubot train --bc/--dagger/--prefill`; a --config file's "bc" mapping overrides them. None
# of these come from the RL Zoo (it has no imitation entries): all are ours, the comment on each
# line says why. Not read by the Zoo.
bc:
  n_envs: 16  # ours: 16 batched envs, so that 2000 steps give 32 starting states of 10 s episodes (the training env_kwargs)
  steps_per_env: 2000  # ours: 32000 expert transitions per round, a tenth of PPO's budget
  action_noise: 0.1  # ours: DART-style executed-action noise of 0.1 (0.4 N m) to cover states off the expert's path
  epochs: 30  # ours
  batch_size: 256  # ours (SB3's SAC batch size)
  learning_rate: 0.001  # ours (Adam)
  lr_decay: true  # ours: cosine decay to 0 over each round, for a precise final fit
  dagger_iterations: 0  # ours: plain BC by default; --dagger N adds rounds
  value_warmup: true  # ours: PPO's value head fitted to Monte Carlo returns of the expert data
  log_std: -4.0  # ours: fine-tuning's exploration std 0.018 (0.07 N m), below the clone's own action error (RMSE 0.05); with the entry's -2 and lr 3e-4, PPO from the v2 clone fell within 250k env-steps (docs/rl-experiments.md, "Fine-tuning the clone")
  critic_warmup_steps: 100000  # ours: 6 PPO updates (256 x 64 env-steps each) that fit only the value head to the clone's v2 returns before the first policy update (docs/rl-experiments.md, "Fine-tuning the clone")
  finetune_learning_rate: 0.00003  # ours: a tenth of PPO's 3e-4; at 3e-4 (log_std -4) the v2 DAgger clone drifted from 7.4e-3 to 1.6e-2 rad held-out RMS in 300k env-steps, at 3e-5 it held (docs/rl-experiments.md, "Fine-tuning the clone")
  finetune_bc_coef: 100.0  # ours: DAPG-style auxiliary cloning loss; without it (or at 10) the fine-tuned policy drifted off the clone (held-out RMS 5e-3 -> 2.5e-2 in 200k env-steps), at 100 its final model kept the clone's level (docs/rl-experiments.md, "Fine-tuning the clone")
  finetune_bc_anneal_steps: 0  # ours: constant weight (an annealed one was not measured)
  freeze_normalization: true  # ours: VecNormalize's statistics (obs from the expert data, returns from its returns) stay fixed while fine-tuning, so the clone keeps the inputs it was cloned on (docs/rl-experiments.md, "Fine-tuning the clone")
  expert_manifold: computed  # docs/expert.md: the expert that tracks best at dt = 0.01 (computed order-5 manifold)
  expert_gains: paper  # docs/expert.md: the paper's gains
  expert_discretisation: implicit  # docs/expert.md: implicit super-twisting (the best at dt = 0.01)
