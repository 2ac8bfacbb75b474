"""Training RL agents: the experiment, tuning, imitation and the SB3 environment adapters.

* :mod:`~agents.rl.train`: ``pendubot train`` as a library call, in named steps; its options
  and hyperparameters in :mod:`~agents.rl.config`, its held-out evaluation and callbacks in
  :mod:`~agents.rl.callbacks`;
* :mod:`~agents.rl.tune`: the Optuna study of ``pendubot tune``;
* :mod:`~agents.rl.imitation`: behaviour cloning and DAgger from the expert;
* :mod:`~agents.rl.vec_env`, :mod:`~agents.rl.randomized_vec_env`,
  :mod:`~agents.rl.residual_env`: SB3 ``VecEnv`` adapters over the batched env;
* :mod:`~agents.rl.learning_curves`: the shipped agents' learning curves.

Training evaluates on the suite, so this wing imports the evaluation and policies wings; no
wing below imports it.
"""
