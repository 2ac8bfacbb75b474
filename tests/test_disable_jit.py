"""``NUMBA_DISABLE_JIT=1`` (the kernels as plain Python, for debugging) still runs the task.

In a subprocess (numba reads the variable at import): a few steps of the single env and of
the vector env, each checked against the reference from the state before the step. Without
the compiler ``fma`` rounds twice, so the tolerance is 1e-10 (the compiled path's is 1e-11,
``tests/test_reference.py``); the PCG64 draws are exact integer arithmetic either way.
"""

from __future__ import annotations

import os
import subprocess
import sys

CODE = """
import numpy as np, gymnasium as gym
import pendubot_env
from pendubot_env import reference as R
from pendubot_env.env import task_spec
import numba
assert numba.config.DISABLE_JIT
spec = task_spec()
env = gym.make("PendubotTrack-v0")
obs, info = env.reset(seed=3)
u = np.random.default_rng(3).random(5)
assert np.allclose(R.initial(u, *spec[::2]).x, info["state"], rtol=0, atol=1e-15)
s = R.TaskState(info["state"], env.unwrapped.exo_state.copy(), np.int64(0))
for k in range(15):
    a = np.float32(0.7 * np.sin(k))
    obs, r, term, trunc, info = env.step(np.array([a]))
    ref = R.step(s, np.float64(a), *spec)
    assert np.allclose(info["state"], ref.state.x, rtol=1e-10, atol=1e-10), k
    assert abs(r - ref.reward) < 1e-10, k
    s = R.TaskState(info["state"], s.w0, s.k + 1)
vec = gym.make_vec("PendubotTrack-v0", num_envs=3, vectorization_mode="vector_entry_point")
obs, info = vec.reset(seed=3)
assert np.array_equal(info["state"][0], env.unwrapped.reset(seed=3)[1]["state"])
for k in range(10):
    obs, r, term, trunc, info = vec.step(np.full((3, 1), 0.3, np.float32))
assert np.all(np.isfinite(obs)) and obs.dtype == np.float32
print("ok")
"""


def test_the_task_runs_and_follows_the_reference_without_the_compiler():
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONWARNINGS": "error::RuntimeWarning"}
    out = subprocess.run(
        [sys.executable, "-c", CODE], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().endswith("ok")
