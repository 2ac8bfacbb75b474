"""The run's progress and the linear schedules of the training's annealed hyperparameters.

Every schedule here is a function of the run's progress alone (env-steps done over the run's
total, as SB3's learning-rate schedules count it: :func:`run_progress`), so that a resumed run
gets the same values as an uninterrupted one. :class:`LinearSchedule` is the line they share:
the run's own value up to progress ``start``, then the line from ``from`` at ``start`` to
``final`` at the end. Its subclasses are the ``exploration_anneal`` and ``entropy_anneal``
hyperparameters (:mod:`agents.rl.exploration`) and ``tolerance_curriculum``
(:mod:`agents.rl.curriculum`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Self

__all__ = ["LinearSchedule", "run_progress"]


def run_progress(model: Any) -> float:
    """Env-steps done over the run's total (SB3's ``1 - progress_remaining``), in [0, 1]: what
    the schedules and ``weight_average``'s start are functions of."""
    total = max(1, int(getattr(model, "_total_timesteps", 0)))
    return min(1.0, model.num_timesteps / total)


def _checked(value: Any, key: str, names: tuple[str, ...]) -> dict[str, float]:
    """The checked numbers of a ``{start, from, final}`` hyperparameter mapping named ``key``:
    exactly ``names``, finite numbers, ``start`` in [0, 1)."""
    if not isinstance(value, Mapping):
        raise TypeError(f"{key} must be a mapping of {list(names)}, got {value!r}")
    unknown = set(value) - set(names)
    missing = [k for k in names if k not in value]
    if unknown or missing:
        raise ValueError(
            f"{key} takes exactly {list(names)}; unknown {sorted(unknown)}, missing {missing}"
        )
    out: dict[str, float] = {}
    for name in names:
        number = value[name]
        if isinstance(number, bool) or not isinstance(number, int | float):
            raise TypeError(f"{key}.{name} must be a number, got {number!r}")
        if not math.isfinite(number):
            raise ValueError(f"{key}.{name} must be finite, got {number}")
        out[name] = float(number)
    if not 0.0 <= out["start"] < 1.0:
        raise ValueError(f"{key}.start must be in [0, 1), got {out['start']}")
    return out


@dataclass(frozen=True)
class LinearSchedule:
    """A value that follows the line from ``from`` at progress ``start`` to ``final`` at the
    end: the checks and the line of the schedules, whose fields are :attr:`NAMES`.

    A subclass is a frozen dataclass with the three fields of :attr:`NAMES` and names its
    hyperparameter in :attr:`KEY`; its errors name the key and the field.
    """

    #: the hyperparameter's key (its errors name it)
    KEY: ClassVar[str]
    #: the fields and the mapping's keys: ``start``, the value at ``start``, at the end
    NAMES: ClassVar[tuple[str, str, str]]

    def __post_init__(self) -> None:
        checked = _checked({k: getattr(self, k) for k in self.NAMES}, self.KEY, self.NAMES)
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_hyperparam(cls, value: Any) -> Self | None:
        """The schedule of a hyperparameter value (None: none); an unknown or missing key is a
        ``ValueError``, a value that is not a number a ``TypeError``."""
        return None if value is None else cls(**_checked(value, cls.KEY, cls.NAMES))

    def at(self, progress: float) -> float | None:
        """The value at ``progress`` in [0, 1] (None before ``start``: the run's own)."""
        start, a, b = (float(getattr(self, k)) for k in self.NAMES)
        if progress < start:
            return None
        frac = min(1.0, (progress - start) / (1.0 - start))
        return a * (1.0 - frac) + b * frac  # a at start and b at the end, exactly
