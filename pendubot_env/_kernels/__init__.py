"""The compiled kernels: the task's batched step and the arithmetic it needs (private).

Nothing outside :mod:`pendubot_env` imports this package; the env, the vector env and the
integrators do. ``README.md`` beside this file states the invariants: the single env and every
row of a batch agree bit for bit, no kernel argument overlaps another, and the on-disk cache
is keyed on the kernels' sources (:mod:`pendubot_env._kernels.cache`, installed here before
any kernel is defined).
"""

from pendubot_env._kernels import cache as _cache

_cache.install()
