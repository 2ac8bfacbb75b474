"""The RL runs of ``docs/rl.md``: named training variants, each trained with
:func:`agents.rl.train.train` and scored on the benchmark suite.

::

    taskset -c 1 python -m benchmarks.ppo_variants --table v2-prototypes [--variants NAME ...]
        [--seeds 0 1] [--runs DIR] [--rerun]
    python -m benchmarks.ppo_variants --list          # the tables, variants and their cost

A *variant* (:data:`VARIANTS`) is an env id, hyperparameter overrides (what ``pendubot train
--config FILE`` takes) and training options (env count, budget, held-out evaluation), trained
for each of its seeds. A *job* is one (variant, seed): ``pendubot train`` into
``RUNS/VARIANT/sSEED``, then its ``best_model.zip`` and its final ``model.zip`` scored on
:func:`agents.evaluation.suite.default_suite` through :func:`agents.evaluation.evaluate.run_suite`
and
:func:`agents.evaluation.evaluate.summarize_results` (success rate, median steady-state RMS per
category). Speed jobs (table ``algo-speed``) are short runs scored by their env-steps/s only.

Each table (:data:`TABLES`) has its results file ``benchmarks/results/ppo_variants/TABLE.json``
(what ``python -m benchmarks.regenerate_docs`` renders into ``docs/rl.md``). The file is the cache:
a job already in it is not run again (``--rerun`` runs it again), and the file is rewritten
after every job with the job's own provenance (date, commit, command, CPU affinity, load), so
an interrupted run loses at most the job under way and the table can be measured in pieces.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.provenance import ROOT, provenance, write_results

RESULTS_DIR = "benchmarks/results/ppo_variants"
_V1, _V2 = "PendubotTrack-v1", "PendubotTrack-v2"
_LIN = {"learning_rate": "lin_3e-4"}
_TARGET_KL = {"target_kl": 0.01}
_INTEGRAL = "agents.policies.integral_obs.ErrorIntegralObservation"


def _policy_kwargs(log_std_init: float = -2.0, width: int = 64) -> str:
    return (f"dict(log_std_init={log_std_init}, ortho_init=True, net_arch=dict(pi=[{width}, "
            f"{width}], vf=[{width}, {width}]), activation_fn=nn.Tanh)")  # fmt: skip


#: The PendubotTrack-v2 entry of ppo.yml until 2026-12-21, whose values the tune study's trial
#: 5 then replaced (lr, minibatches, GAE, entropy, log_std_init): the v2 variants below
#: change one thing of *this* entry, so that they stay what they were measured as.
_V2_ENTRY_1218 = {"learning_rate": 3e-4, "batch_size": 4096, "gae_lambda": 0.95,
                  "ent_coef": 0.0, "policy_kwargs": _policy_kwargs(-2.0)}  # fmt: skip


def _v2(**config: Any) -> dict[str, Any]:
    """``config`` on top of :data:`_V2_ENTRY_1218`."""
    return {**_V2_ENTRY_1218, **config}


def _bc(**config: Any) -> dict[str, Any]:
    """A fine-tuning variant: ``config`` on top of :data:`_V2_ENTRY_1218` but its learning
    rate (``bc.yml``'s ``finetune_learning_rate`` replaces the entry's unless ``config``
    sets one)."""
    base = {k: v for k, v in _V2_ENTRY_1218.items() if k != "learning_rate"}
    return {**base, **config}


#: the fine-tuning variants' run: seed 0, 300k RL env-steps after the clone
_BC = {"bc": True, "seeds": (0,), "timesteps": 300_000, "eval_freq": 50_176}
#: no critic warm-up, no cloning loss
_BC_OFF = {"critic_warmup_steps": 0, "finetune_bc_coef": 0.0}
_NARROW = {"episode_duration": 10.0, "tracking_scale": 0.01}


#: the tuned values of trial 5 (benchmarks/results/tune/best_ppo.yml), as the study drew them
_TUNED_TRIAL5 = {"learning_rate": 0.00097405125185842, "batch_size": 8192, "gae_lambda": 0.98,
                 "ent_coef": 4.12277421891346e-06,
                 "policy_kwargs": _policy_kwargs(-0.2701916124608199)}  # fmt: skip


#: the stability study's seeds and its linear lr decay from trial 5's learning rate to 0
_FIVE = (0, 1, 2, 3, 4)
_LIN_T5 = {"learning_rate": f"lin_{_TUNED_TRIAL5['learning_rate']}"}


@dataclass(frozen=True)
class Variant:
    """One training set-up of a table row.

    Parameters
    ----------
    label : str
        The row's text in ``docs/rl.md``.
    env_id : str
        The env trained on (its hyperparameter entry and reward).
    config : dict
        Overrides of the entry (``pendubot train --config``'s content).
    seeds : tuple of int
        The seeds the table shows.
    algo, n_envs, timesteps, eval_freq, eval_episodes
        :class:`agents.rl.config.TrainOptions` fields (None: the entry's).
    speed_only : bool
        Record env-steps/s only (no suite scoring): the ``algo-speed`` table.
    bc : bool
        Start from the expert's clone (``pendubot train --bc``); ``config["bc"]`` overrides
        ``bc.yml``.
    """

    label: str
    env_id: str = _V2
    config: dict[str, Any] = field(default_factory=dict)
    seeds: tuple[int, ...] = (0, 1, 2)
    algo: str = "ppo"
    n_envs: int | None = None
    timesteps: int | None = None
    eval_freq: int | None = None
    eval_episodes: int = 8
    speed_only: bool = False
    bc: bool = False


#: name -> variant. ``docs/rl.md`` describes each; the budget is the entry's 3M env-steps
#: (256 envs x 64 steps per rollout) unless the overrides say otherwise.
VARIANTS: dict[str, Variant] = {
    # PendubotTrack-v1, the entry as it is, and a linear lr decay over twice the budget
    "v1-default": Variant("`ppo.yml`'s PendubotTrack-v1 entry", env_id=_V1),
    "v1-lin6": Variant("lr linear from 3e-4 to 0 over 6M", env_id=_V1,
                       config={"n_timesteps": 6_000_000, **_LIN}),
    # PendubotTrack-v2: one change each to the entry until 2026-12-21 (_V2_ENTRY_1218)
    "v2-log-std-1": Variant("`log_std_init` -1 (v1's)", seeds=(2,),
                            config=_v2(policy_kwargs=_policy_kwargs(-1.0))),
    "v2-log-std-1-lin8": Variant("`log_std_init` -1, lr linear to 0 over 8M", seeds=(2,),
                                 config=_v2(policy_kwargs=_policy_kwargs(-1.0),
                                           n_timesteps=8_000_000, **_LIN)),
    "v2-narrow-0.05": Variant("narrow kernel scale 0.05 instead of 0.1", seeds=(2,),
                              config=_v2(env_kwargs={"episode_duration": 10.0,
                                                       "tracking_scale": 0.05})),
    "v2-target-kl": Variant("`target_kl` 0.01", config=_v2(**_TARGET_KL)),
    "v2-target-kl-lin9": Variant("`target_kl` 0.01, lr linear to 0 over 9M", seeds=(0,),
                                 config=_v2(**_TARGET_KL, n_timesteps=9_000_000, **_LIN)),
    "v2-target-kl-30s": Variant("`target_kl` 0.01, 30-s training episodes", seeds=(0,),
                                config=_v2(**_TARGET_KL, env_kwargs={"episode_duration": 30.0})),
    "v2-target-kl-gamma": Variant("`target_kl` 0.01, gamma 0.995", seeds=(0,),
                                  config=_v2(**_TARGET_KL, gamma=0.995)),
    "v2-lr1e-4-4ep": Variant("lr 1e-4, 4 epochs", seeds=(0,),
                             config=_v2(learning_rate=1e-4, n_epochs=4)),
    "v2-rollout-256": Variant("`n_steps` 256, `batch_size` 16384", seeds=(0,),
                              config=_v2(n_steps=256, batch_size=16384)),
    "v2-heldout-32": Variant("held-out selection on 32 starts every 75k steps", seeds=(1,),
                             eval_episodes=32, eval_freq=75_000, config=_v2()),
    "v2-256x256": Variant("256x256 networks, 2M env-steps", seeds=(1,), timesteps=2_000_000,
                          config=_v2(policy_kwargs=_policy_kwargs(-2.0, 256))),
    "v2-lin6": Variant("lr linear from 3e-4 to 0 over 6M",
                       config=_v2(n_timesteps=6_000_000, **_LIN)),
    # PendubotTrack-v2 with an observation history (agents.policies.obs_history), _V2_ENTRY_1218
    # otherwise
    "v2-frame-stack-4": Variant("the last 4 frames stacked (`frame_stack: 4`)",
                                config=_v2(frame_stack=4)),
    "v2-integral": Variant("the error integral appended (`env_wrapper`, leak 5 s, clip 1)",
                           config=_v2(env_wrapper=_INTEGRAL)),
    "v2-integral-stack-4": Variant("both: the error integral, 4 frames stacked",
                                   config=_v2(env_wrapper=_INTEGRAL, frame_stack=4)),
    # PendubotTrack-v2 with the best trial of benchmarks.tune_study's study (trial 5; its
    # benchmarks/results/tune/best_ppo.yml), on three seeds: its seed 0 is the study's own
    # "tuned" run of docs/rl.md
    "v2-default": Variant("the entry until 2026-12-21 (lr 3e-4, 4 minibatches, GAE 0.95, "
                          "`log_std_init` -2)", config=_V2_ENTRY_1218),
    "v2-tuned-trial5": Variant("`pendubot tune`'s best trial (lr 9.7e-4, 2 minibatches, GAE "
                               "0.98, `log_std_init` -0.27)", config=_TUNED_TRIAL5),
    # PendubotTrack-v2, the stability study: the entry as it is (pendubot tune's trial 5) and
    # annealing or a trust region on top of it, on five seeds; the final model.zip is what counts
    "v2-stable-entry": Variant("the entry (trial 5, constant lr 9.7e-4)", seeds=_FIVE),
    "v2-stable-lin": Variant("lr linear from 9.7e-4 to 0", seeds=_FIVE, config=_LIN_T5),
    "v2-stable-lin-clip": Variant("lr and `clip_range` linear to 0 (from 9.7e-4, 0.2)",
                                  seeds=_FIVE, config={**_LIN_T5, "clip_range": "lin_0.2"}),
    "v2-stable-lin-kl": Variant("lr linear to 0, `target_kl` 0.02", seeds=_FIVE,
                                config={**_LIN_T5, "target_kl": 0.02}),
    "v2-stable-lin-std1": Variant("lr linear to 0, `log_std_init` -1", seeds=_FIVE,
                                  config={**_LIN_T5, "policy_kwargs": _policy_kwargs(-1.0)}),
    "v2-stable-lin-4.5M": Variant("lr linear to 0 over 4.5M env-steps", seeds=_FIVE,
                                  config={**_LIN_T5, "n_timesteps": 4_500_000}),
    # BC, then PPO fine-tuning on v2 from the seed-0 clone: what keeps the clone (docs/rl.md,
    # "Fine-tuning the clone on v2"), 300k RL env-steps, a held-out evaluation every 50 176
    "bc-entry": Variant("the entry (lr 3e-4, `log_std` -2)", **_BC,
                        config=_bc(learning_rate=3e-4, bc={**_BC_OFF, "log_std": None,
                                                           "finetune_learning_rate": None})),
    "bc-lr-logstd": Variant("lr 3e-5, `log_std` -4", **_BC, config=_bc(bc=_BC_OFF)),
    "bc-warmup": Variant("+ critic warm-up 100k (actor frozen)", **_BC,
                         config=_bc(bc={"finetune_bc_coef": 0.0})),
    "bc-coef-10": Variant("+ auxiliary cloning loss, weight 10", **_BC,
                          config=_bc(bc={"finetune_bc_coef": 10.0})),
    "bc-coef-100": Variant("**+ auxiliary cloning loss, weight 100** (`bc.yml`)", **_BC,
                           config=_bc()),
    "bc-coef-10-narrow": Variant("weight 10, narrow kernel 0.01 rad (`tracking_scale`)", **_BC,
                                 config=_bc(bc={"finetune_bc_coef": 10.0}, env_kwargs=_NARROW)),
    "bc-coef-10-narrow-lr": Variant("the same with lr 1e-4", **_BC,
                                    config=_bc(bc={"finetune_bc_coef": 10.0,
                                                   "finetune_learning_rate": 1e-4},
                                               env_kwargs=_NARROW)),
    # env-steps/s of each algorithm on v1: short runs (SAC/TD3: 4000 of 5008 steps learn)
    "speed-ppo-256": Variant("PPO", env_id=_V1, seeds=(0,), n_envs=256, timesteps=8 * 16384,
                             eval_freq=2 * 16384, eval_episodes=1, speed_only=True),
    **{
        f"speed-{algo}-{n}": Variant(algo.upper(), env_id=_V1, algo=algo, seeds=(0,), n_envs=n,
                                     timesteps=5008, config={"learning_starts": 1000},
                                     eval_freq=1_000_000, eval_episodes=1, speed_only=True)
        for algo in ("sac", "td3") for n in (1, 16)
    },
}  # fmt: skip

_HISTORY = ("v2-frame-stack-4", "v2-integral", "v2-integral-stack-4")

#: table name -> (its variants, the CPU it takes on one core of the reference machine)
TABLES: dict[str, tuple[tuple[str, ...], str]] = {
    "v1-default": (("v1-default",), "about 10 min: 3 runs of 3M env-steps and their scoring"),
    "v1-lin6": (("v1-lin6",), "about 15 min: 3 runs of 6M env-steps"),
    "v2-prototypes": (tuple(k for k in VARIANTS if k.startswith("v2-") and k not in
                            ("v2-lin6", "v2-default", "v2-tuned-trial5", *_HISTORY)
                            and not k.startswith("v2-stable-")),
                      "about 1 h 15 min: 15 runs, 49M env-steps"),
    "v2-lin6": (("v2-lin6",), "about 20 min: 3 runs of 6M env-steps"),
    "v2-history": (_HISTORY, "about 20 min: 9 runs of 3M env-steps"),
    "v2-tuned": (("v2-default", "v2-tuned-trial5"), "about 12 min: 6 runs of 3M env-steps"),
    "v2-stable": (tuple(k for k in VARIANTS if k.startswith("v2-stable-")),
                  "about 1 h 10 min: 30 runs of 3M (4.5M) env-steps and their scoring"),
    "bc-finetune": (tuple(k for k in VARIANTS if k.startswith("bc-")),
                    "about 10 min: 7 clones of 32k expert env-steps, each fine-tuned 300k"),
    "algo-speed": (tuple(k for k in VARIANTS if k.startswith("speed-")),
                   "about 3 min: 5 short runs"),
}  # fmt: skip


def results_file(table: str) -> str:
    return f"{RESULTS_DIR}/{table}.json"


def score_policy(policy: str) -> dict[str, dict[str, float]]:
    """Suite v1 per category for a policy name (``ALGO:PATH``, ``expert``): episodes,
    success rate, median steady-state RMS (inf: none)."""
    from agents.evaluation.evaluate import run_suite, summarize_results
    from agents.evaluation.suite import default_suite

    summary = summarize_results(run_suite(policy, default_suite()))
    return {cat: {"episodes": int(s["episodes"]), "success_rate": float(s["success_rate"]),
                  "rms_error_median": float(s["rms_error_median"])}
            for cat, s in summary.items() if cat != "all"}  # fmt: skip


def expert_scores() -> dict[str, dict[str, float]]:
    """The expert on the same suite (the tables' reference row)."""
    return score_policy("expert")


def train_options(name: str, seed: int, runs: Path) -> Any:
    """The :class:`agents.rl.config.TrainOptions` of one (variant, seed).

    The overrides are parsed as ``pendubot train --config FILE`` parses a file
    (:func:`agents.zoo.parse_entry`: ``policy_kwargs`` from the Zoo's ``"dict(...)"``
    string), so a variant reads like a line of ``ppo.yml``.
    """
    from agents.rl.config import TrainOptions
    from agents.zoo import parse_entry

    v = VARIANTS[name]
    return TrainOptions(
        algo=v.algo, out=runs / name / f"s{seed}", env_id=v.env_id, timesteps=v.timesteps,
        seed=seed, n_envs=v.n_envs, config=parse_entry(v.config, f"variant {name}"),
        eval_freq=v.eval_freq, eval_episodes=v.eval_episodes, progress_bar=False,
        overwrite=True, bc=v.bc,
    )  # fmt: skip


def run_job(name: str, seed: int, runs: Path) -> dict[str, Any]:
    """Train one (variant, seed) into ``runs/NAME/sSEED`` and score it."""
    from agents.rl.train import train

    v = VARIANTS[name]
    out = runs / name / f"s{seed}"
    opts = train_options(name, seed, runs)
    t0 = time.perf_counter()
    res = train(opts, ["ppo_variants", name, str(seed)])
    job: dict[str, Any] = {
        "variant": name, "seed": seed, "env_id": v.env_id, "algo": v.algo,
        "config": v.config, "env_steps": res.rl_env_steps, "train_wall_s": res.wall_time,
        "wall_s": time.perf_counter() - t0,
        "env_steps_per_s": res.rl_env_steps / res.wall_time if res.wall_time else math.nan,
    }  # fmt: skip
    curve = res.eval_curve
    if len(curve) >= 2:  # the rate between the first and the last evaluation, the last included
        a, b = curve[0], curve[-1]
        job["eval_span_env_steps_per_s"] = (b["env_steps"] - a["env_steps"]) / (
            b["wall_time"] - a["wall_time"]
        )
    if v.speed_only:
        return job
    best = out / "best_model.zip"
    job["best_env_steps"] = best_step(curve)
    job["heldout_rms"] = [[int(r["env_steps"]), r["rms_error_median"]] for r in curve]
    job["best"] = score_policy(f"{v.algo}:{best}") if best.is_file() else None
    job["final"] = score_policy(f"{v.algo}:{res.model_path}")
    job["wall_s"] = time.perf_counter() - t0
    return job


def best_step(curve: list[dict[str, Any]]) -> int | None:
    """Env-steps of the evaluation ``best_model.zip`` was saved at: the rule of
    :func:`agents.rl.callbacks.checkpoint_score` (the first of equals)."""
    from agents.rl.callbacks import checkpoint_score

    best, at = None, None
    for r in curve:
        score = checkpoint_score(r)
        if best is None or score > best:
            best, at = score, int(r["env_steps"])
    return at


def iqm(values: Any) -> float:
    """The interquartile mean: the mean after a quarter of the values (rounded down) is cut
    from each end, as ``scipy.stats.trim_mean(values, 0.25)`` and rliable's IQM.

    >>> iqm([0.0, 0.29, 1.0, 1.0, 1.0]), iqm([0.5])
    (0.7633333333333333, 0.5)
    """
    import numpy as np

    x = np.sort(np.asarray(values, dtype=float))
    cut = int(0.25 * x.size)
    return float(x[cut : x.size - cut].mean())


def iqm_ci(values: Any, n_boot: int = 10_000, seed: int = 0) -> tuple[float, float]:
    """A 95 % percentile-bootstrap interval of :func:`iqm` over ``values`` (one per seed;
    the seeds resampled with replacement, ``n_boot`` times, from ``numpy``'s ``seed``)."""
    import numpy as np

    x = np.asarray(values, dtype=float)
    draws = np.random.default_rng(seed).integers(0, x.size, size=(n_boot, x.size))
    boot = [iqm(x[d]) for d in draws]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return float(lo), float(hi)


def load_results(path: Path) -> dict[str, Any]:
    """A results file's data, or an empty one (``{"jobs": {}}``) if there is none yet."""
    if path.is_file():
        data: dict[str, Any] = json.loads(path.read_text())
        return data
    return {"jobs": {}}


def finite_json(obj: Any) -> Any:
    """JSON without NaN/inf: non-finite floats as the strings ``"inf"``/``"nan"``."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_json(v) for v in obj]
    return obj


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", choices=sorted(TABLES), help="the table to measure")
    ap.add_argument("--variants", nargs="+", default=None, help="default: the table's")
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="default: the variant's")
    ap.add_argument("--runs", type=Path, default=Path("runs/ppo_variants"),
                    help="where the run directories go (not committed)")  # fmt: skip
    ap.add_argument("--root", type=Path, default=ROOT, help="the repository (results files)")
    ap.add_argument("--rerun", action="store_true", help="run jobs already in the results")
    ap.add_argument("--list", action="store_true", help="print the tables and variants")
    args = ap.parse_args(argv)
    if args.list:
        for t, (names, cost) in TABLES.items():
            print(f"{t}: {cost}")
            for n in names:
                v = VARIANTS[n]
                print(f"  {n}: {v.label}; {v.env_id}, seeds {list(v.seeds)}, {v.config}")
        return 0
    if args.table is None:
        ap.error("--table is required (or --list)")
    names = args.variants or list(TABLES[args.table][0])
    bad = [n for n in names if n not in TABLES[args.table][0]]
    if bad:
        ap.error(f"not variants of table {args.table}: {bad} (see --list)")
    path = args.root / results_file(args.table)
    data = load_results(path)
    command = f"python -m benchmarks.ppo_variants --table {args.table}"
    if not args.table.startswith("algo-") and ("expert" not in data or args.rerun):
        prov = provenance(command)
        data["expert"] = {"provenance": prov, "suite": expert_scores()}
        write_results(path, finite_json(data))
    for name in names:
        for seed in args.seeds or VARIANTS[name].seeds:
            key = f"{name}:{seed}"
            if key in data["jobs"] and not args.rerun:
                print(f"{key}: in {path.name}, skipped (--rerun runs it again)", flush=True)
                continue
            prov = provenance(f"{command} --variants {name} --seeds {seed}")
            print(f"{key}: training ...", flush=True)
            job = run_job(name, seed, args.runs)
            job["provenance"] = prov
            data["jobs"][key] = job
            data["provenance"] = prov  # the latest job's; each job keeps its own
            write_results(path, finite_json(data))
            print(f"{key}: done in {job['wall_s']:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
