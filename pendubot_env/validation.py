"""Argument checks shared by the public functions: clear errors instead of NaNs downstream."""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "MAX_EPISODE_DURATION",
    "MAX_SUBSTEPS",
    "as_float_array",
    "as_observation",
    "as_state",
    "as_state_and_exo",
    "check_horizon",
    "check_int",
    "check_mapping",
    "check_positive",
    "check_real",
    "check_reset_options",
    "check_seed",
]

#: Most RK4 steps per control period (``substeps``; default 4): one ``step()`` stays well
#: under a second, so Ctrl-C is answered at once.
MAX_SUBSTEPS = 1000
#: Longest episode, s (``episode_duration``; default 30): an hour of simulated time.
MAX_EPISODE_DURATION = 3600.0


def check_horizon(substeps: int, episode_duration: float) -> None:
    """The upper bounds of ``substeps`` (:data:`MAX_SUBSTEPS`) and ``episode_duration``
    (:data:`MAX_EPISODE_DURATION`), checked after their types and lower bounds: beyond them
    one ``step()`` or one episode runs for minutes to forever."""
    if substeps > MAX_SUBSTEPS:
        raise ValueError(f"substeps must be an integer in [1, {MAX_SUBSTEPS}], got {substeps}")
    if episode_duration > MAX_EPISODE_DURATION:
        raise ValueError(
            f"episode_duration must be in (0, {MAX_EPISODE_DURATION:g}] s, got {episode_duration:g}"
        )


def as_float_array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """``value`` as a finite float64 array; a TypeError/ValueError naming ``name`` otherwise."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number or array of real numbers") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {value!r}")
    return arr


def as_state(value: ArrayLike, name: str, size: int = 4) -> NDArray[np.float64]:
    """``value`` as a finite float64 array of shape ``(..., size)``."""
    arr = as_float_array(value, name)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape ({size},) or (..., {size}), got {arr.shape}")
    return arr


def as_state_and_exo(x: ArrayLike, w: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Plant states ``x`` (4,)/(N, 4) and exosystem states ``w`` (2,)/(N, 2), finite float64,
    with batch sizes that broadcast against each other."""
    xa = as_state(x, "x")
    wa = as_state(w, "w", size=2)
    if xa.ndim > 2 or wa.ndim > 2:
        raise ValueError(
            f"x and w must have shape (4,)/(N, 4) and (2,)/(N, 2), got {xa.shape}, {wa.shape}"
        )
    try:
        np.broadcast_shapes(xa.shape[:-1], wa.shape[:-1])
    except ValueError:
        raise ValueError(
            f"x and w must have the same batch size, got {xa.shape} and {wa.shape}"
        ) from None
    return xa, wa


def as_observation(observation: object) -> tuple[NDArray[np.float64], bool]:
    """Observations ``(q1, q2, dq1, dq2, w1, w2, ...)`` of shape (6+,) or (N, 6+) as a finite
    float64 array of shape (N, 6+), and whether the input was a single observation."""
    if isinstance(observation, dict):
        raise TypeError("observation must be an array, not a dict")
    obs = as_float_array(observation, "observation")  # type: ignore[arg-type]
    if obs.ndim not in (1, 2) or obs.shape[-1] < 6:
        raise ValueError(
            f"observation must have shape (6,) or (N, 6) (extra columns allowed), got {obs.shape}"
        )
    return obs.reshape(-1, obs.shape[-1]), obs.ndim == 1


def check_real(value: object, name: str) -> float:
    """A finite real number (bools and strings refused) as a float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def check_positive(value: object, name: str, *, strict: bool = True) -> float:
    """A finite real ``> 0`` (``>= 0`` when ``strict`` is False) as a float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not np.isfinite(v) or (v <= 0.0 if strict else v < 0.0):
        rng = "> 0" if strict else ">= 0"
        raise ValueError(f"{name} must be finite and {rng}, got {value}")
    return v


def check_int(value: object, name: str, minimum: int = 1) -> int:
    """An integer ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value}")
    return int(value)


def check_reset_options(options: object, allowed: frozenset[str]) -> Mapping[str, Any]:
    """``reset(options=...)`` as a mapping (``{}`` for None); unknown keys are an error."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = set(options) - allowed
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    return options


def check_mapping(
    value: object, name: str, allowed: tuple[str, ...], complete: bool = False
) -> dict[str, Any]:
    """``value`` as a dict with string keys among ``allowed`` (all of them if ``complete``).

    Raises ``TypeError`` if ``value`` is not a mapping or has a non-string key, and
    ``ValueError`` naming the unknown or missing keys and listing the allowed ones.
    """
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a dict (mapping), got {type(value).__name__}")
    bad = [k for k in value if not isinstance(k, str)]
    if bad:
        raise TypeError(f"{name} keys must be strings, got {bad!r}")
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ValueError(f"{name}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    if complete:
        missing = [k for k in allowed if k not in value]
        if missing:
            raise ValueError(f"{name}: missing key(s) {missing} (a complete set is required)")
    return dict(value)


def check_seed(value: object, name: str = "seed") -> int | None:
    """``None`` or an integer ``>= 0`` (what ``numpy.random.SeedSequence`` accepts)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be None or an integer >= 0, got {type(value).__name__}")
    if int(value) < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {value}")
    return int(value)
