"""The versioned benchmark suite of ``pendubot compare``: seeded initial conditions, reference
variations and perturbed plants, identical for every policy.

A :class:`Suite` is plain data: each :class:`Condition` fixes the plant's parameters, the
exosystem frequency, the initial plant state and the initial exosystem state, so results from
different runs, machines and policies are comparable as long as :data:`SUITE_VERSION` is the
same. Any change to :func:`default_suite` bumps :data:`SUITE_VERSION` and is recorded in
CHANGELOG.md; :meth:`Suite.to_dict` is written next to every result.

Suite version 1 (``default_suite()``), 20 s per episode at dt = 0.01 (metrics over [10, 20] s):

==========  ====  ========================================================================
category    runs  conditions
==========  ====  ========================================================================
nominal     17    the paper's case (x0 = (1.3, 0.2, 0, 0), w0 = (0, 1)) and 16 starts drawn
                  by ``PendubotTrack-v0``'s own reset (seeds 1000-1015): alpha 0.3, amplitude 1
reference   32    8 seeded starts each for amplitude 0.5 and 1.3 (alpha 0.3) and for alpha
                  0.15 and 0.6 rad/s (amplitude 1) -- outside the env's training distribution
plant       40    8 seeded starts each on perturbed plants (alpha 0.3, amplitude 1): both
                  masses +20 %, both masses -20 %, both inertias +50 %, lc2 +10 %, and viscous
                  friction mu1 = mu2 = 0.01 N m s
==========  ====  ========================================================================

The controllers keep the *nominal* model on the perturbed plants (the robustness test), and
are told the condition's alpha (the exosystem is known in the regulator problem; SB3 agents
see only ``w``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pendubot_env import ENV_ID
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import check_positive

__all__ = ["SUITE_VERSION", "Condition", "Suite", "default_suite", "quick_suite"]

#: Version of :func:`default_suite`'s definition.
SUITE_VERSION = "1"

#: The paper's initial state and exosystem state (Section V).
_PAPER_X0 = (1.3, 0.2, 0.0, 0.0)
_PAPER_W0 = (0.0, 1.0)


@dataclass(frozen=True)
class Condition:
    """One episode of the suite.

    Attributes
    ----------
    name : str
        Unique within the suite, e.g. ``"nominal/seed1003"``.
    category : {"nominal", "reference", "plant"}
    group : str
        Conditions of one group share ``plant`` and ``alpha`` (and are simulated as a batch).
    x0 : tuple of 4 floats
        Initial ``(q1, q2, dq1, dq2)``, rad and rad/s.
    w0 : tuple of 2 floats
        Initial ``(w1, w2)``; amplitude ``hypot(w1, w2)``, reference ``r = w2``.
    alpha : float
        Exosystem frequency, rad/s.
    plant : PendubotParams
        The plant's true parameters.
    """

    name: str
    category: str
    group: str
    x0: tuple[float, float, float, float]
    w0: tuple[float, float]
    alpha: float
    plant: PendubotParams = field(default_factory=PendubotParams)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (plant as the fields that differ from the paper's)."""
        nominal = PendubotParams().to_dict()
        changed = {k: v for k, v in self.plant.to_dict().items() if v != nominal[k]}
        return {
            "name": self.name,
            "category": self.category,
            "group": self.group,
            "x0": list(self.x0),
            "w0": list(self.w0),
            "alpha": self.alpha,
            "plant_changes": changed,
        }


@dataclass(frozen=True)
class Suite:
    """A set of conditions with the simulation settings shared by all of them.

    Attributes
    ----------
    version : str
    duration : float
        Episode length, s.
    dt : float
        Control period, s.
    conditions : tuple of Condition
    """

    version: str
    duration: float
    dt: float
    conditions: tuple[Condition, ...]

    def __post_init__(self) -> None:
        check_positive(self.duration, "duration")
        check_positive(self.dt, "dt")
        names = [c.name for c in self.conditions]
        if not names:
            raise ValueError("a suite needs at least one condition")
        if len(set(names)) != len(names):
            raise ValueError("condition names must be unique")

    def groups(self) -> dict[str, list[Condition]]:
        """Conditions by group, in suite order."""
        out: dict[str, list[Condition]] = {}
        for c in self.conditions:
            out.setdefault(c.group, []).append(c)
        for g, cs in out.items():
            if len({(c.plant, c.alpha) for c in cs}) != 1:
                raise ValueError(f"group {g!r} mixes plants or frequencies")
        return out

    def to_dict(self) -> dict[str, Any]:
        """The definition, written next to every result."""
        return {
            "suite_version": self.version,
            "env_id": ENV_ID,
            "duration": self.duration,
            "dt": self.dt,
            "conditions": [c.to_dict() for c in self.conditions],
        }


def _env_starts(
    seeds: list[int], alpha: float, amplitude: float
) -> list[tuple[tuple[float, float, float, float], tuple[float, float]]]:
    """Initial ``(x0, w0)`` drawn by ``PendubotTrack-v0``'s reset with each seed."""
    env = PendubotTrackEnv(exo=ExosystemParams(alpha=alpha, amplitude=amplitude))
    out = []
    for s in seeds:
        _, info = env.reset(seed=s)
        x, w = np.asarray(info["state"], float), np.asarray(info["exo_state"], float)
        out.append(((x[0], x[1], x[2], x[3]), (w[0], w[1])))
    env.close()
    return out


def _group(
    category: str,
    group: str,
    seeds: list[int],
    *,
    alpha: float = 0.3,
    amplitude: float = 1.0,
    plant: PendubotParams | None = None,
) -> list[Condition]:
    plant = PendubotParams() if plant is None else plant
    return [
        Condition(f"{group}/seed{s}", category, group, x0, w0, alpha, plant)
        for s, (x0, w0) in zip(seeds, _env_starts(seeds, alpha, amplitude), strict=True)
    ]


def default_suite(*, dt: float = 0.01) -> Suite:
    """Suite version 1 (see the module docstring), 89 episodes of 20 s."""
    nominal_seeds = list(range(1000, 1016))
    seeds8 = list(range(2000, 2008))
    p = PendubotParams()
    conds = [Condition("nominal/paper", "nominal", "nominal", _PAPER_X0, _PAPER_W0, 0.3, p)]
    conds += _group("nominal", "nominal", nominal_seeds)
    conds += _group("reference", "amplitude-0.5", seeds8, amplitude=0.5)
    conds += _group("reference", "amplitude-1.3", seeds8, amplitude=1.3)
    conds += _group("reference", "alpha-0.15", seeds8, alpha=0.15)
    conds += _group("reference", "alpha-0.6", seeds8, alpha=0.6)
    plants = {
        "masses+20%": p.scaled(m1=1.2, m2=1.2),
        "masses-20%": p.scaled(m1=0.8, m2=0.8),
        "inertias+50%": p.scaled(I1=1.5, I2=1.5),
        "lc2+10%": p.scaled(lc2=1.1),
        "friction-0.01": p.replace(mu1=0.01, mu2=0.01),
    }
    for label, plant in plants.items():
        conds += _group("plant", label, seeds8, plant=plant)
    return Suite(SUITE_VERSION, 20.0, float(dt), tuple(conds))


def quick_suite(*, dt: float = 0.01) -> Suite:
    """A small subset of :func:`default_suite` (one condition per group, 12 s), for tests and
    ``--quick`` runs; its results are not comparable with the full suite's."""
    full = default_suite(dt=dt)
    first: dict[str, Condition] = {}
    for c in full.conditions:
        first.setdefault(c.group, c)
    return Suite(f"{SUITE_VERSION}-quick", 12.0, float(dt), tuple(first.values()))


def amplitude(cond: Condition) -> float:
    """The reference amplitude of a condition, rad."""
    return math.hypot(*cond.w0)
