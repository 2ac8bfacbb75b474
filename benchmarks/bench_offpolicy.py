"""SB3 / sb3-contrib against SBX (sbx-rl, JAX) on PendubotTrack-v2: SAC, TD3, TQC and CrossQ.

Two measurements per algorithm and back-end, with the same hyperparameters on both:

throughput
    env-steps/s of ``model.learn`` on the package's batched ``VecEnv``
    (:class:`agents.rl.vec_env.PendubotSB3VecEnv`) after ``learning_starts``, at two
    collection settings: one env with one gradient step per env-step (UTD 1, the probe's
    ``train_freq`` 1) and 16 envs with 4 gradient steps per vector step of 16 transitions
    (UTD 0.25). The window starts after a warm-up (JIT compilation, first updates).
learning
    a short training at equal env-steps at the vectorised setting, scored with the held-out
    evaluation of ``pendubot train`` (:func:`agents.rl.callbacks.eval_starts`,
    :func:`agents.rl.callbacks.evaluate_starts`: the seeded starts, 30 s episodes, the
    package's metrics): success rate, mean return, median steady-state RMS error.

The hyperparameters are those of the package's ``agents/hyperparams/ALGO.yml`` entry for
PendubotTrack-v2 (learning rate, buffer, batch, gamma, tau, noise, policy delay, 64x64 nets)
without gSDE and ``log_std_init``, which SBX's SAC, TQC and CrossQ do not implement; anything
the file does not set is each library's default. One XLA / torch thread; run it pinned::

    taskset -c 1 python -m benchmarks.bench_offpolicy --json \
        benchmarks/results/bench_offpolicy/results.json

Prints a Markdown table; ``--json`` writes the results with their provenance.
"""

from __future__ import annotations

import os

# one thread for XLA (set before jax is imported anywhere in this process)
os.environ.setdefault(
    "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
)
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import argparse
import importlib
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.provenance import ROOT, provenance, write_results

ALGOS = ("sac", "td3", "tqc", "crossq")
BACKENDS = ("sb3", "sbx")
CLASSES = {
    ("sac", "sb3"): "stable_baselines3:SAC",
    ("td3", "sb3"): "stable_baselines3:TD3",
    ("tqc", "sb3"): "sb3_contrib:TQC",
    ("crossq", "sb3"): "sb3_contrib:CrossQ",
    ("sac", "sbx"): "sbx:SAC",
    ("td3", "sbx"): "sbx:TD3",
    ("tqc", "sbx"): "sbx:TQC",
    ("crossq", "sbx"): "sbx:CrossQ",
}
#: (n_envs, gradient steps per vector step): UTD = gradient steps / (n_envs * train_freq)
SETTINGS = ((1, 1), (16, 4))
ENV_ID = "PendubotTrack-v2"
#: keys of the package's entries that are not constructor arguments, or that SBX lacks
_DROP = {"n_timesteps", "n_envs", "policy", "normalize", "env_kwargs", "use_sde"}
_DROP |= {"noise_type", "noise_std", "train_freq", "gradient_steps"}


def common_hyperparams(algo: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """The constructor keywords both back-ends get (the package's v2 entry without gSDE and
    ``log_std_init``; no schedule or noise object yet) and the training env's kwargs."""
    from agents.rl.config import load_hyperparams
    from pendubot_env import ENV_KWARGS

    hp, _ = load_hyperparams(algo, env_id=ENV_ID)
    kwargs = {k: v for k, v in hp.items() if k not in _DROP}
    pk = dict(kwargs.get("policy_kwargs") or {})
    pk.pop("log_std_init", None)
    kwargs["policy_kwargs"] = pk
    if hp.get("noise_type") == "normal":
        kwargs["noise_std"] = float(hp.get("noise_std", 0.1))
    env_kwargs = {**ENV_KWARGS[ENV_ID], **dict(hp.get("env_kwargs") or {})}
    return kwargs, env_kwargs


def make_model(algo: str, backend: str, n_envs: int, grad: int, seed: int, **over: Any) -> Any:
    """The model of ``algo`` on ``backend`` on ``n_envs`` batched envs, ``train_freq`` one
    vector step, ``grad`` gradient steps per vector step."""
    import torch as th
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.rl.vec_env import PendubotSB3VecEnv

    th.set_num_threads(1)
    kwargs, env_kwargs = common_hyperparams(algo)
    kwargs.update(over)
    std = kwargs.pop("noise_std", None)
    if std is not None:
        kwargs["action_noise"] = NormalActionNoise(np.zeros(1), np.full(1, std))
    module, _, name = CLASSES[(algo, backend)].partition(":")
    cls = getattr(importlib.import_module(module), name)
    venv = VecMonitor(PendubotSB3VecEnv(n_envs, full_info=False, **env_kwargs))
    return cls(
        "MlpPolicy",
        venv,
        train_freq=1,
        gradient_steps=grad,
        seed=seed,
        device="cpu",
        verbose=0,
        **kwargs,
    )


def _timer(start: int) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Timer(BaseCallback):
        """Wall and CPU time at the first step at or past ``start`` env-steps."""

        def __init__(self) -> None:
            super().__init__()
            self.t0: tuple[float, float, int] | None = None

        def _on_step(self) -> bool:
            if self.t0 is None and self.num_timesteps >= start:
                self.t0 = (time.perf_counter(), time.process_time(), self.num_timesteps)
            return True

    return Timer()


def throughput(algo: str, backend: str, n_envs: int, grad: int, steps: int) -> dict[str, Any]:
    """env-steps/s over ``steps`` env-steps after ``learning_starts`` 1000 and a warm-up of
    20 vector steps of updates."""
    model = make_model(algo, backend, n_envs, grad, 0, learning_starts=1000)
    timer = _timer(1000 + 20 * n_envs)
    total = 1000 + 20 * n_envs + steps
    model.learn(total, callback=timer)
    t1, c1 = time.perf_counter(), time.process_time()
    assert timer.t0 is not None
    t0, c0, n0 = timer.t0
    n = int(model.num_timesteps) - n0
    return {
        "algo": algo,
        "backend": backend,
        "n_envs": n_envs,
        "gradient_steps_per_vector_step": grad,
        "utd": grad / n_envs,
        "env_steps": n,
        "env_steps_per_s": n / (t1 - t0),
        "env_steps_per_cpu_s": n / (c1 - c0),
    }


class _Deterministic:
    """A model's deterministic ``predict`` in the package's closed loop."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic=True):
        action, _ = self.model.predict(np.asarray(obs, np.float32), deterministic=True)
        return np.asarray(action, np.float32), state


def learning(algo: str, backend: str, steps: int, seed: int, n_eval: int) -> dict[str, Any]:
    """Train ``steps`` env-steps at 16 envs / UTD 0.25 and score the final model on the first
    ``n_eval`` held-out starts of ``pendubot train``'s evaluation."""
    from agents.rl.callbacks import eval_starts, evaluate_starts

    n_envs, grad = SETTINGS[1]
    model = make_model(algo, backend, n_envs, grad, seed)
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    _, env_kwargs = common_hyperparams(algo)
    eval_kwargs = {k: v for k, v in env_kwargs.items() if k != "episode_duration"}
    x0, w0 = eval_starts(n_eval, eval_kwargs)
    res = evaluate_starts(_Deterministic(model), x0, w0, eval_kwargs)
    rms = float(res["rms_error_median"])
    return {
        "algo": algo,
        "backend": backend,
        "seed": seed,
        "n_envs": n_envs,
        "utd": grad / n_envs,
        "env_steps": int(model.num_timesteps),
        "wall_time_s": wall,
        "eval_starts": n_eval,
        "success_rate": float(res["success_rate"]),
        "terminated_rate": float(res["terminated_rate"]),
        "mean_return": float(res["mean_return"]),
        "rms_error_median": rms if math.isfinite(rms) else None,
    }


def table(results: dict[str, Any]) -> str:
    """The Markdown table: per algorithm and back-end, the two rates and the learning scores."""
    rate = {(r["algo"], r["backend"], r["n_envs"]): r for r in results.get("throughput", [])}
    learn = {(r["algo"], r["backend"]): r for r in results.get("learning", [])}
    prov = results.get("throughput_provenance", results["provenance"])
    lprov = results.get("learning_provenance", prov)
    lines = [
        "| algo | back-end | env-steps/s (per CPU s), 1 env, UTD 1 "
        "| env-steps/s (per CPU s), 16 envs, UTD 0.25 "
        "| success | mean return | median RMS (rad) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for algo in ALGOS:
        for backend in BACKENDS:
            cells = [algo, backend]
            for n_envs, _ in SETTINGS:
                r = rate.get((algo, backend, n_envs))
                rates = (r["env_steps_per_s"], r["env_steps_per_cpu_s"]) if r else None
                cells.append(f"{rates[0]:.0f} ({rates[1]:.0f})" if rates else "")
            r = learn.get((algo, backend))
            if r:
                rms = r["rms_error_median"]
                cells += [f"{r['success_rate']:.2f}", f"{r['mean_return']:.0f}"]
                cells.append("inf" if rms is None else f"{rms:.3g}")
            else:
                cells += ["", "", ""]
            if len(cells) > 2 and any(cells[2:]):
                lines.append("| " + " | ".join(cells) + " |")
    steps = {r["env_steps"] for r in results.get("learning", [])}
    lines.append("")
    lines.append(
        f"{prov['date']}, commit {prov['commit']}, CPU {prov['cpu']}, cores "
        f"{prov['cpu_affinity']}, load average {prov['load_average']} at the start, "
        f"{results.get('load_average_after_throughput', '?')} after the timed runs, "
        f"{results.get('load_average_end', '?')} at the end; learning ({lprov['date']}, commit "
        f"{lprov['commit']}, load average {lprov['load_average']} at its start): "
        f"{sorted(steps)} env-steps, seed {results.get('seed')}, "
        f"{results.get('eval_starts')} held-out starts; versions {prov['versions']}"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    parser.add_argument("--backends", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    parser.add_argument("--throughput-steps", type=int, default=3000, help="env-steps timed")
    parser.add_argument("--learn-steps", type=int, default=50_000, help="0: no learning runs")
    parser.add_argument("--no-throughput", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-starts", type=int, default=32)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--update",
        action="store_true",
        help="keep the --json file's part this run does not measure (throughput or learning)",
    )
    parser.add_argument("--table", type=Path, default=None, help="print a results file's table")
    args = parser.parse_args(argv)
    if args.table is not None:
        saved = json.loads(args.table.read_text())
        print(table(saved))
        return dict(saved)
    stamp = provenance("python -m benchmarks.bench_offpolicy")
    stamp["versions"].update(_more_versions())
    results: dict[str, Any] = {
        "provenance": stamp,
        "xla_flags": os.environ.get("XLA_FLAGS"),
        "hyperparams": {a: common_hyperparams(a)[0] for a in args.algos},
        "seed": args.seed,
        "eval_starts": args.eval_starts,
        "throughput": [],
        "learning": [],
    }
    if args.update and args.json is not None and _path(args.json).is_file():
        _keep(results, json.loads(_path(args.json).read_text()), args)
    if not args.no_throughput:
        results["throughput_provenance"] = stamp
    if args.learn_steps > 0:
        results["learning_provenance"] = stamp
    runs = [(a, b) for a in args.algos for b in args.backends]
    # every timed window first (short), then the learning runs, whose score does not depend
    # on the machine's load
    for algo, backend in runs:
        for n_envs, grad in () if args.no_throughput else SETTINGS:
            r = throughput(algo, backend, n_envs, grad, args.throughput_steps)
            results["throughput"].append(r)
            print(f"{algo} {backend} n_envs {n_envs}: {r['env_steps_per_s']:.0f} env-steps/s")
            _save(args.json, results)
    if not args.no_throughput:
        results["load_average_after_throughput"] = round(os.getloadavg()[0], 2)
    for algo, backend in runs:
        if args.learn_steps > 0:
            r = learning(algo, backend, args.learn_steps, args.seed, args.eval_starts)
            r["commit"], r["load_average_start"] = stamp["commit"], stamp["load_average"]
            results["learning"].append(r)
            print(f"{algo} {backend} learning: {r}")
            _save(args.json, results)
    results["load_average_end"] = round(os.getloadavg()[0], 2)
    _save(args.json, results)
    print(table(results))
    return results


def _keep(results: dict[str, Any], old: dict[str, Any], args: argparse.Namespace) -> None:
    """``--update``: the old file's part that this run does not measure, with its provenance
    (and the learning rows of the algorithms it does not train)."""
    part = "throughput" if args.no_throughput else "learning"  # the part not measured
    results[part] = old.get(part, [])
    results[f"{part}_provenance"] = old.get(f"{part}_provenance", old["provenance"])
    if part == "throughput":
        results["load_average_after_throughput"] = old.get("load_average_after_throughput")
        mine = {(a, b) for a in args.algos for b in args.backends}
        kept = [r for r in old.get("learning", []) if (r["algo"], r["backend"]) not in mine]
        results["learning"] = kept
        results["hyperparams"] = {**old.get("hyperparams", {}), **results["hyperparams"]}


def _more_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("sb3-contrib", "sbx-rl", "jax", "flax", "optax"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out


def _path(path: Path) -> Path:
    return path if path.is_absolute() else ROOT / path


def _save(path: Path | None, results: dict[str, Any]) -> None:
    if path is not None:
        write_results(_path(path), results)


if __name__ == "__main__":
    main()
