"""Everything with SB3's ``predict``: the policies the package evaluates and trains.

* :mod:`~agents.policies.base`: the ``predict`` protocol;
* :mod:`~agents.policies.classical`: the super-twisting expert and the baselines by name,
  and :func:`~agents.policies.classical.make_expert` from an env;
* :mod:`~agents.policies.sb3_models`: SB3 model files with the package's metadata, safe
  loading, the shipped agents;
* :mod:`~agents.policies.residual`: the expert plus a learned, bounded correction;
* :mod:`~agents.policies.obs_history` and :mod:`~agents.policies.integral_obs`: what a policy
  sees of the past (frame stack, error integral);
* :mod:`~agents.policies.registry`: every policy by name (``expert``, ``ppo:PATH``,
  ``shipped:NAME``, ...) for the commands.

This wing imports the controllers, the env and :mod:`agents.outputs`, :mod:`agents.algos`,
:mod:`agents.zoo`; never the evaluation, training or command-line wings.
"""
