"""Scoring policies: rollouts, the batched closed loop, metrics and the studies built on them.

* :mod:`~agents.evaluation.rollout`: one recorded episode of a single env
  (:class:`~agents.evaluation.rollout.Trajectory`);
* :mod:`~agents.evaluation.batch_rollout`: the batched closed loop on the env's kernels;
* :mod:`~agents.evaluation.metrics`: the metrics of a trajectory, the same for every policy;
* :mod:`~agents.evaluation.suite` and :mod:`~agents.evaluation.evaluate`: the versioned
  benchmark suite and the one evaluation path;
* :mod:`~agents.evaluation.compare`, :mod:`~agents.evaluation.robustness`,
  :mod:`~agents.evaluation.roa`: the comparison, the robustness sweep, region-of-attraction maps;
* :mod:`~agents.evaluation.paper` and :mod:`~agents.evaluation.reproduce`: the paper's scenario.

This wing imports the policies wing and the top-level modules; never training or the
command line.
"""
