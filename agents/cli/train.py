"""``pendubot train``: train an RL agent (optionally expert-guided) on PendubotTrack.

Parses the options into :class:`agents.rl.config.TrainOptions` and calls
:func:`agents.rl.train.train`; Ctrl-C saves the model so far.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.algos import ALGO_NAMES
from agents.outputs import EXIT_INTERRUPTED, UsageError
from agents.policies.residual import (
    DEFAULT_BOUND,
)
from agents.rl.config import TrainOptions, read_config
from agents.rl.train import TrainingInterrupted, train
from pendubot_env import ENV_ID_V2, ENV_KWARGS

__all__ = ["add_arguments", "run"]


# ------------------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pendubot train``."""
    _add_run_options(parser)
    _add_expert_options(parser)
    _add_evaluation_options(parser)


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    """The algorithm, env, budget, seed, envs, hyperparameters and run directory."""
    parser.add_argument("--algo", required=True, choices=ALGO_NAMES)
    parser.add_argument(
        "--env",
        default=ENV_ID_V2,
        choices=sorted(ENV_KWARGS),
        dest="env_id",
        help=f"env id to train on (default {ENV_ID_V2})",
    )
    parser.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="RL env-steps (default: n_timesteps of the hyperparameters; "
        "0 with --bc: behaviour cloning alone)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=None, dest="n_envs")
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="JSON or YAML file overriding hyperparameters (and 'bc' settings); a Zoo YAML "
        "file keyed by env id gives its --env entry",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="run directory (default runs/METHOD_sSEED)"
    )


def _add_expert_options(parser: argparse.ArgumentParser) -> None:
    """The expert's help: behaviour cloning, DAgger, the replay-buffer prefill, the residual."""
    parser.add_argument("--bc", action="store_true", help="initialise by behaviour cloning")
    parser.add_argument("--dagger", type=int, default=None, help="DAgger rounds after BC")
    parser.add_argument(
        "--prefill",
        type=int,
        default=0,
        help="off-policy algorithms: expert transitions written into the replay buffer",
    )
    parser.add_argument(
        "--residual",
        type=float,
        nargs="?",
        const=DEFAULT_BOUND,
        default=None,
        metavar="BOUND",
        help="train a bounded correction of the expert's torque, |correction| <= BOUND N m "
        f"(default {DEFAULT_BOUND}), on randomised plants and references",
    )


def _add_evaluation_options(parser: argparse.ArgumentParser) -> None:
    """The held-out evaluation, the logs and progress, threads and overwriting."""
    parser.add_argument("--eval-freq", type=int, default=None, dest="eval_freq")
    parser.add_argument("--eval-episodes", type=int, default=8, dest="eval_episodes")
    parser.add_argument(
        "--eval-duration",
        type=float,
        default=30.0,
        dest="eval_duration",
        help="evaluation episode length, s (default 30)",
    )
    parser.add_argument("--tensorboard", action="store_true", help="TensorBoard logs in OUT/tb")
    parser.add_argument(
        "--quiet",
        "--no-progress",
        action="store_false",
        dest="progress_bar",
        help="no progress bar and no per-evaluation lines (the final summary line stays)",
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous run in --out (the files of its manifest)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted run in --out from its checkpoint (model, optimiser, "
        "normalisation, replay buffer, step count); without one, start it there",
    )


def run(args: argparse.Namespace) -> int:
    """Entry point of ``pendubot train``.

    Returns 0; on Ctrl-C the model so far is saved and the exit code is
    :data:`agents.outputs.EXIT_INTERRUPTED` (one line on stderr says what was saved).
    """
    try:
        config = {} if args.config is None else read_config(args.config, args.env_id)
        probe = TrainOptions(
            algo=args.algo,
            out=Path("."),
            env_id=args.env_id,
            timesteps=args.timesteps,
            bc=args.bc,
            prefill=args.prefill,
            residual=args.residual,
        )
        out = args.out or Path("runs") / f"{probe.method_name}_s{args.seed}"
        opts = TrainOptions(
            algo=args.algo,
            out=out,
            env_id=args.env_id,
            timesteps=args.timesteps,
            seed=args.seed,
            n_envs=args.n_envs,
            config=config,
            bc=args.bc,
            dagger=args.dagger,
            prefill=args.prefill,
            eval_freq=args.eval_freq,
            eval_episodes=args.eval_episodes,
            eval_duration=args.eval_duration,
            tensorboard=args.tensorboard,
            progress_bar=args.progress_bar,
            threads=args.threads,
            overwrite=args.overwrite,
            residual=args.residual,
            resume=args.resume,
        )
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    try:
        res = train(opts, sys.argv[2:] if len(sys.argv) > 2 else None)
    except TrainingInterrupted as exc:
        r = exc.result
        print(
            f"pendubot train: interrupted after {r.rl_env_steps} RL env-steps; saved the model "
            f"so far to {r.model_path} and {r.run_dir / 'summary.json'} (interrupted)",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    ev = res.final_eval
    print(
        f"{opts.method_name}: {res.rl_env_steps} RL env-steps + {res.expert_env_steps} expert "
        f"env-steps in {res.wall_time:.1f} s; held-out eval: success {ev['success_rate']:.2f}, "
        f"median steady-state RMS {ev['rms_error_median']:.3g} rad -> {res.model_path}"
    )
    return 0
