"""The classical controllers by name: the super-twisting expert and the baselines.

:data:`CONTROLLERS` maps each name to a description and a factory
``(params, alpha, dt, tau_max) -> policy``; :func:`make_expert` builds the expert from an
environment's control period and torque limit. :mod:`agents.policies.registry`
adds the SB3 model files and the shipped agents on top.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from agents.policies.base import Policy
from controllers.baselines import BlockControl, LinearRegulator, NonlinearRegulator, ZeroTorque
from controllers.policy import SuperTwistingExpert
from pendubot_env.params import PendubotParams

ControllerFactory = Callable[[PendubotParams, float, float, float], Policy]


def _expert(p: PendubotParams, alpha: float, dt: float, tau_max: float) -> Policy:
    return SuperTwistingExpert(
        p,
        alpha=alpha,
        manifold="computed",
        gains="paper",
        dt=dt,
        tau_max=tau_max,
        discretisation="implicit",
    )


def _expert_paper(p: PendubotParams, alpha: float, dt: float, tau_max: float) -> Policy:
    return SuperTwistingExpert(
        p,
        alpha=alpha,
        manifold="paper",
        gains="paper",
        dt=dt,
        tau_max=tau_max,
        discretisation="explicit",
    )


def _smc1(p: PendubotParams, alpha: float, dt: float, tau_max: float) -> Policy:
    return SuperTwistingExpert(
        p,
        alpha=alpha,
        manifold="computed",
        gains="paper",
        dt=dt,
        tau_max=tau_max,
        law="first_order",
    )


#: Each controller's name -> (description, factory ``(params, alpha, dt, tau_max) -> policy``).
CONTROLLERS: dict[str, tuple[str, ControllerFactory]] = {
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


def make_expert(env: gym.Env[Any, Any], **kwargs: Any) -> SuperTwistingExpert:
    """A :class:`~controllers.policy.SuperTwistingExpert` with ``dt`` and ``tau_max`` taken
    from ``env.unwrapped``.

    Other keyword arguments go to the constructor (an unknown one is a ``TypeError``);
    passing ``dt`` or ``tau_max`` is a ``ValueError`` (they are the env's). The nominal
    ``params`` stay the controller's own (default: the paper's), whatever the env's plant.
    """
    for key in ("dt", "tau_max"):
        if key in kwargs:
            raise ValueError(f"{key} is read from the environment; do not pass it to make_expert")
    base = env.unwrapped
    try:
        dt, tau_max = float(base.dt), float(base.tau_max)  # type: ignore[attr-defined]
    except AttributeError:
        raise TypeError("env.unwrapped must have attributes dt and tau_max") from None
    return SuperTwistingExpert(dt=dt, tau_max=tau_max, **kwargs)
