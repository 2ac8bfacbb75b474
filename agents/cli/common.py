"""What the evaluation commands share: torch's thread count, and the default policies.

torch's default is a thread per core. Evaluating a small MLP on one batch per control
period, those threads mostly wait on each other, and beside another process they fight it
for the cores; ``pendubot train`` therefore runs torch on one thread (``--threads``), and
``evaluate``, ``compare``, ``robustness`` and ``roa`` do the same, with the same flag.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from agents.outputs import UsageError
from agents.policies.registry import POLICY_NAMES, available_policies, unavailable_shipped

__all__ = ["MAX_THREADS", "add_threads_argument", "default_policies", "use_torch_threads"]

#: The most torch threads accepted (far above any core count this package is run on).
MAX_THREADS = 256


def add_threads_argument(parser: argparse.ArgumentParser) -> None:
    """``--threads N``: torch's intra-op threads for the SB3 policies (default 1)."""
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads for the SB3 policies (default 1, as pendubot train)",
    )


def use_torch_threads(threads: int, policies: Sequence[str]) -> None:
    """Check ``--threads`` and set torch's thread count if a policy needs torch.

    Controllers alone import no torch (nor need the RL extra), so nothing is set for them.

    Raises
    ------
    UsageError
        ``threads`` is not an integer in ``[1, MAX_THREADS]``.
    """
    if isinstance(threads, bool) or not isinstance(threads, int):
        raise UsageError(f"--threads must be an integer, got {threads!r}")
    if not 1 <= threads <= MAX_THREADS:
        raise UsageError(f"--threads must be in [1, {MAX_THREADS}], got {threads}")
    if all(name in POLICY_NAMES for name in policies):
        return
    try:
        import torch
    except ImportError:  # the policy's own loading names the missing extra
        return
    torch.set_num_threads(threads)


def default_policies(command: str) -> list[str]:
    """The policies of ``pendubot COMMAND`` without ``--policy``: every controller and every
    shipped agent that can load here (:func:`agents.policies.registry.available_policies`).
    Each shipped agent left out (its algorithm's extra is not installed: an SBX agent without
    the ``sbx`` extra) is one line on stderr, ``pendubot COMMAND: skipped shipped:NAME: ...``;
    named with ``--policy``, such an agent is an error that names the extra."""
    for name, why in unavailable_shipped().items():
        print(f"pendubot {command}: skipped {name}: {why}", file=sys.stderr)
    return available_policies()
