"""Where the time of one batched PendubotTrack-v0 step goes, at N = 4096 (ns per env-step).

Runs the vector env for 300 steps of random actions (so that some sub-envs are falling and
some resetting), saves its state, then times, interleaved and over many repetitions (the
medians are printed):

* the compiled step ``task_batch_step`` on that saved state with 0, 1 and 4 RK4 substeps
  (0: everything but the integration; the difference 4 - 0 is the integration);
* restoring the saved state (subtracted from the three above);
* ``PendubotBatch.check_actions`` and ``PendubotBatch.info`` (the Python edge);
* a whole ``env.step`` with autoresets.

    taskset -c 0 python benchmarks/bench_step_parts.py [--reps 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pendubot_env.task import task_batch_step
from pendubot_env.vector import PendubotTrackVectorEnv

N = 4096


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=300)
    args = parser.parse_args()
    env = PendubotTrackVectorEnv(N)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (300, N, 1)).astype(np.float32)
    for a in acts:
        env.step(a)
    b = env.batch
    saved = [b.x.copy(), b.w0.copy(), b.w.copy(), b.k.copy(), b._rng.copy()]
    resetting = env._autoreset.copy()
    action = acts[0, :, 0].astype(np.float64)

    def restore() -> None:
        for dst, src in zip((b.x, b.w0, b.w, b.k, b._rng), saved, strict=True):
            dst[...] = src

    def kernel(substeps: int):
        args = list(b._step_args)
        args[2] = substeps

        def run() -> None:
            restore()
            task_batch_step(
                b.x, b.w0, b.w, b.k, b.code, action.copy(), resetting, b._rng, b._work,
                b.obs, b._out, b._state_out, b._exo_out, b._flags, b._exo_table,
                *args, *b._reset_args,
            )  # fmt: skip

        return run

    parts = {
        "restore": lambda: (restore(), action.copy()),
        "kernel0": kernel(0),
        "kernel1": kernel(1),
        "kernel4": kernel(4),
        "check_actions": lambda: b.check_actions(acts[1]),
        "info": lambda: b.info(copy=False),
        "env.step": lambda: env.step(acts[2]),
    }
    times: dict[str, list[float]] = {k: [] for k in parts}
    for f in parts.values():
        f()
    for _ in range(args.reps):
        for name, f in parts.items():
            t0 = time.perf_counter()
            f()
            times[name].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) * 1e9 / N for k, v in times.items()}
    rest = med["kernel0"] - med["restore"]
    rk4 = med["kernel4"] - med["kernel0"]
    rows = [
        ("4 RK4 substeps (kernel4 - kernel0)", rk4),
        ("one RK4 substep (kernel1 - kernel0)", med["kernel1"] - med["kernel0"]),
        ("rest of the kernel: resets, outcome, reward, obs, info arrays", rest),
        ("check_actions", med["check_actions"]),
        ("info dict", med["info"]),
        ("whole env.step (autoresets included)", med["env.step"]),
        (
            "  of which outside the kernel, check and info",
            med["env.step"] - rk4 - rest - med["check_actions"] - med["info"],
        ),
    ]
    print(f"N = {N}, medians of {args.reps} interleaved repetitions, ns per env-step")
    for name, v in rows:
        print(f"{name:<64}{v:>8.1f}")
    print(f"env-steps/s of the whole step: {1e9 / med['env.step']:,.0f}")


if __name__ == "__main__":
    main()
