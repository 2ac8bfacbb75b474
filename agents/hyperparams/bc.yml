# Behaviour cloning / DAgger / replay pre-fill settings (agents.imitation.BCConfig), read by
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
  log_std: null  # ours: keep the policy's log_std_init after cloning
  freeze_normalization: true  # ours: VecNormalize's statistics (obs from the expert data, returns from its returns) stay fixed while fine-tuning, so the clone keeps the inputs it was cloned on (docs/rl.md, "Fine-tuning the clone on v2")
  expert_manifold: computed  # docs/expert.md: the expert that tracks best at dt = 0.01 (computed order-5 manifold)
  expert_gains: paper  # docs/expert.md: the paper's gains
  expert_discretisation: implicit  # docs/expert.md: implicit super-twisting (the best at dt = 0.01)
