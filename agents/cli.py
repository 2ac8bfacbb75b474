"""The ``pendubot`` command line.

Each subcommand lives in its own module and is imported only when it runs, so that
``pendubot --help`` stays fast and a subcommand's heavy imports (torch, matplotlib) are paid
only by that subcommand.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: subcommand -> module providing ``add_arguments(parser)`` and ``run(args) -> int``
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "reproduce": ("agents.reproduce", "run the paper's scenario with the expert; write fig2.png"),
    "evaluate": ("agents.evaluate", "score one policy on seeded episodes of PendubotTrack-v0"),
    "compare": ("agents.compare", "every policy on the versioned benchmark suite; tables, plots"),
    "roa": ("agents.roa", "region-of-attraction maps over initial (q1, q2)"),
    "robustness": ("agents.robustness", "robustness sweep: every policy under perturbations"),
    "train": ("agents.train", "train PPO/SAC/TD3 (optionally expert-guided) on PendubotTrack-v0"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pendubot",
        description="Pendubot output tracking: the super-twisting expert, baselines and RL agents.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pendubot`` console script."""
    args = build_parser().parse_args(argv)
    module = importlib.import_module(SUBCOMMANDS[args.command][0])
    return int(module.run(args))


if __name__ == "__main__":
    sys.exit(main())
