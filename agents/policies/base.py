"""The policy protocol every policy of the package follows: SB3's ``predict``.

A policy is anything with ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)``: an SB3 model, the super-twisting expert, a baseline
controller, the residual agent.

Several policies acting on disjoint rows of one batch, behind one ``predict`` (the
evaluation's split policies, the residual agent's experts of several frequencies), route the
rows with :func:`predict_on_rows`, and gather per-row results with :func:`scatter_rows`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import DTypeLike, NDArray

__all__ = ["Policy", "RowSelector", "predict_on_rows", "scatter_rows"]


class Policy(Protocol):
    """SB3's ``PolicyPredictor`` protocol (``stable_baselines3.common.type_aliases``)."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> tuple[Any, Any]: ...


#: The rows of a batch that one policy acts on: an index array or a slice.
RowSelector = NDArray[np.integer[Any]] | slice


def _count(rows: RowSelector, n: int) -> int:
    """How many of ``n`` rows ``rows`` selects."""
    return len(range(*rows.indices(n))) if isinstance(rows, slice) else len(rows)


def _put(out: NDArray[Any], rows: RowSelector, values: Any, what: str) -> None:
    """``out[rows] = values``, ``values`` (cast to ``out``'s dtype) reshaped to those rows;
    a ValueError naming ``what`` unless it holds exactly as many values."""
    v = np.asarray(values, dtype=out.dtype)
    shape = (_count(rows, len(out)), *out.shape[1:])
    if v.size != math.prod(shape):
        raise ValueError(f"{what} has shape {v.shape}; its {shape[0]} rows want shape {shape}")
    out[rows] = v.reshape(shape)


def scatter_rows(
    out: NDArray[Any], rows: Sequence[RowSelector], parts: Sequence[Any], what: str = "part"
) -> NDArray[Any]:
    """Write ``parts[j]`` into the rows ``rows[j]`` of ``out`` and return ``out``.

    Parameters
    ----------
    out : ndarray, shape (n, ...)
        Filled in place; rows that no selector names are left as they are.
    rows : sequence of RowSelector
        One index array or slice per part.
    parts : sequence of array_like
        ``parts[j]`` holds one value per element of ``out[rows[j]]`` (any shape of that
        size: it is reshaped), cast to ``out``'s dtype.
    what : str
        What a part is, for the error.

    Returns
    -------
    ndarray
        ``out``.

    Raises
    ------
    ValueError
        If ``rows`` and ``parts`` differ in length, or a part has the wrong number of values.
    """
    if len(rows) != len(parts):
        raise ValueError(f"one {what} per row selector: {len(parts)} for {len(rows)}")
    for j, (r, v) in enumerate(zip(rows, parts, strict=True)):
        _put(out, r, v, f"{what} {j}")
    return out


def predict_on_rows(
    policies: Sequence[Policy],
    rows: Sequence[RowSelector],
    n: int,
    observation: Any,
    states: Sequence[Any] | None = None,
    episode_start: Any = None,
    deterministic: bool = True,
    *,
    skip: Sequence[bool] | None = None,
    dtype: DTypeLike = np.float64,
) -> tuple[NDArray[Any], tuple[Any, ...]]:
    """SB3's ``predict`` of several policies, each on its own rows of one batch of ``n``.

    ``policies[j]`` is asked for the rows ``rows[j]`` alone (their observations, their
    ``episode_start``, its own recurrent state ``states[j]``), so each row gets exactly what
    its policy would give it in a batch of its own; its actions fill those rows of one
    ``(n, 1)`` array.

    Parameters
    ----------
    policies : sequence of Policy
    rows : sequence of RowSelector
        ``rows[j]``: the rows of ``policies[j]``, an index array or a slice (disjoint).
    n : int
        The rows of the batch.
    observation : ndarray, shape (n, ...)
        Indexed by each selector as it is (not converted).
    states : sequence, optional
        One recurrent state per policy, as its ``predict`` takes it (``None``: ``None`` each).
    episode_start : array_like of bool, shape (n,), optional
    deterministic : bool
    skip : sequence of bool, optional
        Policies not to ask (their rows keep zero actions and their states are returned as
        they came): those whose rows are all gone or over.
    dtype : dtype
        Of the actions (each policy's are cast to it).

    Returns
    -------
    actions : ndarray, shape (n, 1), of ``dtype``
        Zero on the rows of no policy asked.
    states : tuple
        Each policy's new state, in order.

    Raises
    ------
    ValueError
        If ``policies``, ``rows``, ``states`` and ``skip`` differ in length (before any policy
        is asked), or a policy returns other than one action per row of its own.
    """
    k = len(policies)
    states = [None] * k if states is None else list(states)
    skip = [False] * k if skip is None else list(skip)
    if not len(rows) == len(states) == len(skip) == k:
        raise ValueError(
            f"one row selector, state and skip flag per policy: {k} policies, {len(rows)} "
            f"selectors, {len(states)} states, {len(skip)} flags"
        )
    actions = np.zeros((n, 1), dtype=dtype)
    new_states = []
    for j, (pol, r, s, done) in enumerate(zip(policies, rows, states, skip, strict=True)):
        if done:  # its actions would be ignored
            new_states.append(s)
            continue
        es = None if episode_start is None else np.asarray(episode_start)[r]
        a, s2 = pol.predict(observation[r], state=s, episode_start=es, deterministic=deterministic)
        _put(actions, r, a, f"the action of policy {j}")
        new_states.append(s2)
    return actions, tuple(new_states)
