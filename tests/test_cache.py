"""numba's on-disk cache follows every kernel source (``pendubot_env/_kernels/cache.py``).

A copy of the package is compiled into an empty cache, then its ``accel_core`` (in
``model.py``, inlined into the kernel of ``_kernels/task.py``) is edited: the next run must
compute with the edited dynamics, and a run after it must load that from the cache. With
numba's own per-file stamps the kernel in ``task.py`` would keep the old dynamics. Likewise
for the record layout, derived from the order of ``TaskConfig``'s fields in ``config.py``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import pendubot_env

CODE = (
    "from pendubot_env.integrators import rk4_step\n"
    "from pendubot_env.params import PendubotParams\n"
    "print(repr(float(rk4_step([1.4, 0.1, 0.0, 0.0], 0.5, 0.01, PendubotParams())[3])))\n"
)


def _run(root: Path, cache: Path, script: Path | None = None) -> tuple[float, str]:
    env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(cache)}
    env["NUMBA_DEBUG_CACHE"] = "1"
    env.pop("NUMBA_DISABLE_JIT", None)
    args = ["-c", CODE] if script is None else [str(script)]
    out = subprocess.run(
        [sys.executable, *args], env=env, capture_output=True, text=True, check=True,
        cwd=root,
    )  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1]), out.stdout


@pytest.mark.slow
def test_an_edited_accel_core_takes_effect_and_is_cached_again(tmp_path):
    src = Path(pendubot_env.__file__).resolve().parent
    root = tmp_path / "pkg"
    shutil.copytree(src, root / "pendubot_env", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    before, log = _run(root, cache)
    assert "data saved" in log  # compiled into the empty cache
    again, log = _run(root, cache)
    assert again == before and "data loaded" in log and "data saved" not in log

    model = root / "pendubot_env" / "model.py"
    text = model.read_text()
    line = "    ddq2 = -fma(d11, h2, d12 * r1) * inv_det\n"
    assert line in text  # the test edits the line that defines ddq2
    model.write_text(text.replace(line, line + "    ddq2 = 2.0 * ddq2\n"))
    edited, log = _run(root, cache)
    assert edited != before and "data saved" in log  # compiled again, with the edit
    assert abs(edited - before) > 1e-3 * abs(before)
    cached, log = _run(root, cache)
    assert cached == edited and "data saved" not in log


REWARD_CODE = (
    "import numpy as np\n"
    "from pendubot_env.batch import PendubotBatch\n"
    "from pendubot_env.config import TaskConfig\n"
    "from pendubot_env.params import ExosystemParams, PendubotParams\n"
    "config = TaskConfig(tracking_scale=0.3, torque_weight=0.2)\n"
    "b = PendubotBatch(1, config, PendubotParams(), ExosystemParams())\n"
    "b.seed_rows(np.arange(1), [0])\n"
    "b.reset_rows(np.arange(1))\n"
    "b.step(np.array([0.5]))\n"
    "print(repr(float(b.reward[0])))\n"
)


@pytest.mark.slow
def test_a_reordered_task_field_moves_the_record_and_the_kernels_follow(tmp_path):
    """The record layout is derived from the order of TaskConfig's fields: swapping two of
    them moves their REC_* offsets, which the kernels hold as compiled constants. The next
    run must compile again and compute the same reward (a stale kernel would read the
    tracking scale as the torque weight and the other way round)."""
    src = Path(pendubot_env.__file__).resolve().parent
    root = tmp_path / "pkg"
    shutil.copytree(src, root / "pendubot_env", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    code = root / "run.py"
    code.write_text(REWARD_CODE)
    before, log = _run(root, cache, code)
    assert "data saved" in log

    config = root / "pendubot_env" / "config.py"
    text = config.read_text()
    blocks = {
        name: re.search(rf"    {name}: float = _task_field\(\n[^\n]*\n    \)\n", text)
        for name in ("tracking_scale", "torque_weight")
    }
    a, b = blocks["tracking_scale"], blocks["torque_weight"]
    assert a is not None and b is not None and a.end() == b.start()  # adjacent, in this order
    config.write_text(text[: a.start()] + b.group() + a.group() + text[b.end() :])
    after, log = _run(root, cache, code)
    assert "data saved" in log  # compiled again with the new offsets
    assert after == before


def test_the_controllers_compiled_law_is_stamped_with_the_kernel_sources():
    """controllers/_compiled.py inlines the model's accel_core, so its cache must follow an
    edit of model.py: its functions get the kernel stamp, and the file is one of the
    sources (an edit of it recompiles the kernels too, which is harmless)."""
    import controllers._compiled as compiled
    from pendubot_env._kernels import cache

    path = Path(compiled.__file__).resolve()
    assert path in cache.KERNEL_SOURCES
    fn = compiled.implicit_super_twisting_batch
    locator = cache._InTree.from_function(fn.py_func, str(path))
    assert locator is not None and locator.get_source_stamp() == cache.source_stamp()
