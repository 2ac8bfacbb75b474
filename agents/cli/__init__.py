"""The ``pendubot`` command line.

Each subcommand lives in its own module and is imported only when it runs, so that
``pendubot --help`` stays fast and a subcommand's heavy imports (torch, matplotlib) are paid
only by that subcommand.

Errors end as one line on stderr with the exit codes of :mod:`agents.outputs`: a user error
(:class:`agents.outputs.UsageError`) exits 2 before any work, an output that cannot be
written 3, an interrupt (Ctrl-C, SIGTERM, SIGHUP) 130; ``docs/cli.md`` has the details.
SIGINT interrupts also where the command started with it ignored (a script's background
command), SIGHUP not (``nohup``).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import warnings
from collections.abc import Sequence
from typing import Any, TextIO

from agents.outputs import (
    EXIT_INTERRUPTED,
    EXIT_OUTPUT,
    EXIT_USAGE,
    UsageError,
    is_interrupt,
    signals_as_interrupt,
)

#: subcommand -> module providing ``add_arguments(parser)`` and ``run(args) -> int``
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "reproduce": (
        "agents.cli.reproduce",
        "run the paper's scenario with the expert; write fig2.png",
    ),
    "evaluate": ("agents.cli.evaluate", "score one policy on seeded episodes of PendubotTrack-v2"),
    "compare": (
        "agents.cli.compare",
        "every policy on the versioned benchmark suite; tables, plots",
    ),
    "roa": ("agents.cli.roa", "region-of-attraction maps over initial (q1, q2)"),
    "robustness": ("agents.cli.robustness", "robustness sweep: every policy under perturbations"),
    "render": (
        "agents.cli.render",
        "a video of each policy's rollout (MP4 or GIF), side by side for several",
    ),
    "train": (
        "agents.cli.train",
        "train an RL agent (optionally expert-guided) on PendubotTrack-v2 (or -v1, -v0)",
    ),
    "tune": (
        "agents.cli.tune",
        "tune an RL agent's hyperparameters with Optuna (one or many workers)",
    ),
    "sweep": (
        "agents.cli.sweep",
        "a grid of training runs (algorithms x seeds) on Dask; its IQM report",
    ),
}


#: subcommands whose module needs the ``rl`` extra (stable-baselines3, torch)
_NEEDS_RL = frozenset({"train", "tune", "sweep"})


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; only ``command``'s module is imported (none for ``None``).

    Importing every subcommand would make ``pendubot reproduce`` pay for torch and fail on
    an install without the ``rl`` extra.
    """
    parser = argparse.ArgumentParser(
        prog="pendubot",
        description="Pendubot output tracking: the super-twisting expert, baselines and RL agents.",
    )
    parser.add_argument("--version", action="version", version=f"pendubot {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            importlib.import_module(module).add_arguments(p)
    return parser


def _version() -> str:
    """The package version, read without importing the env (numba) or the agents (torch)."""
    from importlib import metadata

    try:
        return metadata.version("pendubot")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


def _one_line_warnings(command: str) -> None:
    """Show warnings as ``pendubot COMMAND: warning: ...`` (one line, no source line)."""

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        del category, filename, lineno, line
        print(f"pendubot {command}: warning: {message}", file=file or sys.stderr)

    warnings.showwarning = show


def _command(argv: Sequence[str]) -> str | None:
    for arg in argv:
        if not arg.startswith("-"):
            return arg if arg in SUBCOMMANDS else None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pendubot`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _command(argv)
    try:
        parser = build_parser(command)
    except ImportError as exc:
        if command in _NEEDS_RL:
            print(
                f"pendubot {command}: error: needs the RL extra "
                f"(pip install 'pendubot[rl]'): {exc}",
                file=sys.stderr,
            )
            return 2
        raise
    args = parser.parse_args(argv)
    name = str(args.command)
    shown = warnings.showwarning
    _one_line_warnings(name)
    try:
        module: Any = importlib.import_module(SUBCOMMANDS[name][0])
        # SIGTERM, SIGHUP: saved and marked as Ctrl-C is. SIGINT also where it came ignored:
        # a shell without job control (a script's `pendubot train ... &`) starts background
        # commands so, and a `kill -INT` of the command was lost; nohup ignores SIGHUP only
        with signals_as_interrupt(), signals_as_interrupt((signal.SIGINT,), even_if_ignored=True):
            return int(module.run(args))
    except UsageError as exc:
        print(f"pendubot {name}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ImportError as exc:  # an optional extra that the command needs is not installed
        print(f"pendubot {name}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (KeyboardInterrupt, SystemError) as exc:
        if not is_interrupt(exc):  # a SystemError of numba's from a Ctrl-C in its kernel
            raise
        print(f"pendubot {name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        print(f"pendubot {name}: error: {exc}", file=sys.stderr)
        return EXIT_OUTPUT
    finally:
        warnings.showwarning = shown
