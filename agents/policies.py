"""Every policy of the comparison by name: the expert, the baselines and SB3 agents.

A policy name is one of :data:`POLICY_NAMES` (controllers built here with the controller's
*nominal* model, whatever the plant) or ``"ALGO:PATH"`` for a stable-baselines3 model file
(``ppo:runs/ppo/model.zip``, ``sac:...``, ``td3:...``), or ``"shipped:NAME"`` for an agent
shipped with the package (:func:`agents.sb3_models.shipped_agents`). Everything returned
satisfies SB3's ``predict`` protocol (:class:`agents.rollout.Policy`) and takes the env's raw
observation ``(q1, q2, dq1, dq2, w1, w2)``.

====================  ====================================================================
name                  policy
====================  ====================================================================
expert                super-twisting expert: computed order-5 manifold, the paper's gains,
                      implicit discretisation (the package's recommended design at dt 0.01)
expert-paper          the paper's design as printed: cubic manifold (eq. 25), the paper's
                      gains, explicit super-twisting (what ``pendubot reproduce`` runs)
first-order-smc       first-order sliding mode ``tau = -K sign(sigma)`` on the expert's surface
block-control         block-control linearisation without sliding mode, sigma' = -5 sigma
nonlinear-regulator   classical nonlinear regulator: manifold + steady-state input + LQR
linear-regulator      classical linear regulator: Francis equations at upright + LQR
zero                  zero torque
====================  ====================================================================
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path

from agents.rollout import Policy
from controllers.baselines import BlockControl, LinearRegulator, NonlinearRegulator, ZeroTorque
from controllers.manifold import PAPER_ALPHA
from controllers.policy import SuperTwistingExpert
from pendubot_env.params import PendubotParams
from pendubot_env.validation import check_positive

__all__ = [
    "POLICY_NAMES",
    "SB3_ALGOS",
    "available_policies",
    "describe_policy",
    "make_policy",
    "policy_label",
]

_Factory = Callable[[PendubotParams, float, float, float], Policy]


def _expert(p: PendubotParams, alpha: float, dt: float, tau_max: float) -> Policy:
    return SuperTwistingExpert(
        p, alpha=alpha, manifold="computed", gains="paper", dt=dt, tau_max=tau_max,
        discretisation="implicit",
    )  # fmt: skip


def _expert_paper(p: PendubotParams, alpha: float, dt: float, tau_max: float) -> Policy:
    return SuperTwistingExpert(
        p, alpha=alpha, manifold="paper", gains="paper", dt=dt, tau_max=tau_max,
        discretisation="explicit",
    )  # fmt: skip


def _smc1(p: PendubotParams, alpha: float, dt: float, tau_max: float) -> Policy:
    return SuperTwistingExpert(
        p, alpha=alpha, manifold="computed", gains="paper", dt=dt, tau_max=tau_max,
        law="first_order",
    )  # fmt: skip


_REGISTRY: dict[str, tuple[str, _Factory]] = {
    "expert": (
        "super-twisting expert (computed manifold, paper gains, implicit)",
        _expert,
    ),
    "expert-paper": (
        "super-twisting as printed (paper manifold and gains, explicit)",
        _expert_paper,
    ),
    "first-order-smc": ("first-order sliding mode on the expert's surface", _smc1),
    "block-control": (
        "block control without sliding mode (sigma' = -5 sigma)",
        lambda p, a, dt, tm: BlockControl(p, alpha=a, tau_max=tm),
    ),
    "nonlinear-regulator": (
        "nonlinear regulator: manifold + steady-state input + LQR",
        lambda p, a, dt, tm: NonlinearRegulator(p, alpha=a, tau_max=tm),
    ),
    "linear-regulator": (
        "linear regulator: Francis at upright + LQR",
        lambda p, a, dt, tm: LinearRegulator(p, alpha=a, tau_max=tm),
    ),
    "zero": ("zero torque", lambda p, a, dt, tm: ZeroTorque(p, tau_max=tm)),
}

#: The controllers available by name, in table order.
POLICY_NAMES: tuple[str, ...] = tuple(_REGISTRY)
#: Algorithms accepted in ``"ALGO:PATH"``.
SB3_ALGOS: tuple[str, ...] = ("ppo", "sac", "td3")


def _shipped() -> dict[str, Path]:
    try:
        from agents.sb3_models import shipped_agents
    except ImportError:  # the RL extra (stable-baselines3, torch) is not installed
        return {}
    return dict(shipped_agents())


def _split(name: str) -> tuple[str, str]:
    if not isinstance(name, str):
        raise TypeError(f"policy name must be a str, got {type(name).__name__}")
    if name in _REGISTRY:
        return "controller", name
    prefix, sep, rest = name.partition(":")
    if sep and prefix in SB3_ALGOS and rest:
        return prefix, rest
    if sep and prefix == "shipped" and rest:
        return "shipped", rest
    raise ValueError(
        f"unknown policy {name!r}: expected one of {list(POLICY_NAMES)}, "
        f"'ALGO:PATH' with ALGO in {list(SB3_ALGOS)}, or 'shipped:NAME'"
    )


def policy_label(name: str) -> str:
    """A short label for tables and plots (``"ppo:runs/x/model.zip"`` -> ``"ppo (x)"``)."""
    kind, rest = _split(name)
    if kind == "controller":
        return name
    if kind == "shipped":
        return f"{rest} (shipped)"
    parent = Path(rest).parent.name or Path(rest).stem
    return f"{kind} ({parent})"


def describe_policy(name: str) -> str:
    """One line describing the policy."""
    kind, rest = _split(name)
    if kind == "controller":
        return _REGISTRY[name][0]
    if kind == "shipped":
        return f"shipped RL agent {rest!r}"
    return f"stable-baselines3 {kind.upper()} model {rest}"


def available_policies(*, include_shipped: bool = True) -> list[str]:
    """The controllers of :data:`POLICY_NAMES` followed by ``"shipped:NAME"`` for each
    agent shipped with the package (none if the RL extra is not installed)."""
    names = list(POLICY_NAMES)
    if include_shipped:
        names += [f"shipped:{k}" for k in sorted(_shipped())]
    return names


@functools.lru_cache(maxsize=16)
def _load_sb3(algo: str, path: str) -> Policy:
    try:
        from agents.sb3_models import load_agent
    except ImportError as exc:  # pragma: no cover - depends on the installed extras
        raise ImportError(
            f"loading {algo}:{path} needs the RL extra: pip install 'pendubot[rl]' ({exc})"
        ) from exc
    return load_agent(algo, path)


def make_policy(
    name: str,
    *,
    params: PendubotParams | None = None,
    alpha: float = PAPER_ALPHA,
    dt: float = 0.01,
    tau_max: float = 4.0,
) -> Policy:
    """Build the policy called ``name``.

    Parameters
    ----------
    name : str
        One of :data:`POLICY_NAMES`, ``"ALGO:PATH"`` or ``"shipped:NAME"``.
    params : PendubotParams, optional
        The controller's nominal model (default: the paper's). Keep it nominal when the plant
        is perturbed: that is what a robustness test measures. Ignored by SB3 agents.
    alpha : float
        Exosystem frequency the controller is designed for, rad/s (> 0). The regulators
        know the exosystem (it is part of the regulator problem); SB3 agents only see ``w``
        and ignore this.
    dt : float
        Control period, s (> 0); must be the env's.
    tau_max : float
        Torque limit, N m (> 0); must be the env's.

    Returns
    -------
    Policy
        An object with SB3's ``predict(obs, state, episode_start, deterministic)``.

    Raises
    ------
    ValueError
        Unknown name, bad ``alpha``/``dt``/``tau_max``, unknown shipped agent, or an SB3
        model file that is missing, corrupt or for another env (from
        :func:`agents.sb3_models.load_agent`).
    """
    kind, rest = _split(name)
    alpha = check_positive(alpha, "alpha")
    dt = check_positive(dt, "dt")
    tau_max = check_positive(tau_max, "tau_max")
    if params is None:
        params = PendubotParams()
    if not isinstance(params, PendubotParams):
        raise TypeError(f"params must be a PendubotParams or None, got {type(params).__name__}")
    if kind == "controller":
        return _REGISTRY[name][1](params, alpha, dt, tau_max)
    if kind == "shipped":
        shipped = _shipped()
        if rest not in shipped:
            raise ValueError(
                f"unknown shipped agent {rest!r}; shipped agents: {sorted(shipped) or 'none'}"
            )
        # the algorithm is recorded in the file's metadata
        return _load_sb3("auto", str(Path(shipped[rest])))
    return _load_sb3(kind, rest)
