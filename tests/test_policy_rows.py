"""Several policies on disjoint rows of one batch (agents.policies.base.predict_on_rows and
scatter_rows): each policy sees its own rows, state and episode starts, and its actions land
on those rows. The expected values are written out row by row, not computed by the routing."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policies.base import predict_on_rows, scatter_rows


class _Recorder:
    """A policy whose action is ``scale * obs[:, 0] + offset`` (flat, shape (m,)), recording
    what it was given; its state counts its calls (an int, not rows)."""

    def __init__(self, scale: float, offset: float) -> None:
        self.scale, self.offset = scale, offset
        self.seen: list[tuple[np.ndarray, object, object, bool]] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.seen.append((observation.copy(), state, episode_start, deterministic))
        calls = 1 if state is None else state + 1
        return (self.scale * observation[:, 0] + self.offset).astype(np.float32), calls


class _Accumulate:
    """A recurrent policy with one state row per row: ``state + obs[:, 0] + offset``, reset to
    zero where an episode starts; the action is the new state (shape (m, 1))."""

    def __init__(self, offset: float) -> None:
        self.offset = offset

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        m = len(observation)
        s = np.zeros((m, 1)) if state is None else np.array(state, dtype=np.float64)
        if episode_start is not None:
            s[np.asarray(episode_start, dtype=bool)] = 0.0
        new = s + observation[:, :1].astype(np.float64) + self.offset
        return new.astype(np.float32), new


class _Fixed:
    """A policy returning a fixed action array whatever its rows (for wrong shapes)."""

    def __init__(self, action) -> None:
        self.action = np.asarray(action)
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        return self.action, state


def _obs(n: int) -> np.ndarray:
    """Row ``i``'s first observation is ``i + 0.5`` (the rest is not used)."""
    obs = np.zeros((n, 6), dtype=np.float32)
    obs[:, 0] = np.arange(n) + 0.5
    return obs


def test_an_index_array_and_a_slice_route_their_rows() -> None:
    """Policy A on the rows [5, 0, 3] (out of order), B on the slice 1:3, row 4 on neither:
    each sees exactly its rows and episode starts, its actions land on them (A: 2 x + 1,
    B: -x), row 4 stays zero; float64 by default, float32 when asked."""
    a, b = _Recorder(2.0, 1.0), _Recorder(-1.0, 0.0)
    rows = [np.array([5, 0, 3]), slice(1, 3)]
    start = np.array([True, False, True, False, True, True])
    actions, states = predict_on_rows([a, b], rows, 6, _obs(6), None, start, False)
    # rows 0..5: A(0.5), B(1.5), B(2.5), A(3.5), nobody, A(5.5)
    want = np.array([[2.0], [-1.5], [-2.5], [8.0], [0.0], [12.0]])
    assert actions.dtype == np.float64 and actions.shape == (6, 1)
    np.testing.assert_array_equal(actions, want)  # exact: small multiples of 0.5
    assert states == (1, 1)
    (obs_a, s_a, es_a, det_a), (obs_b, s_b, es_b, det_b) = a.seen[0], b.seen[0]
    np.testing.assert_array_equal(obs_a[:, 0], [5.5, 0.5, 3.5])
    np.testing.assert_array_equal(obs_b[:, 0], [1.5, 2.5])
    np.testing.assert_array_equal(es_a, [True, True, False])
    np.testing.assert_array_equal(es_b, [False, True])
    assert s_a is None and s_b is None and det_a is False and det_b is False
    low, _ = predict_on_rows([a, b], rows, 6, _obs(6), dtype=np.float32)
    assert low.dtype == np.float32
    np.testing.assert_array_equal(low, want.astype(np.float32))
    assert a.seen[1][2] is None  # no episode_start: None for each


def test_each_policy_keeps_its_own_state_and_a_skipped_one_is_not_asked() -> None:
    """The states come back in policy order and go back to the policy they came from; a
    skipped policy is not asked, its state is returned as it was and its rows stay zero."""
    a, b = _Recorder(1.0, 0.0), _Recorder(1.0, 0.0)
    rows = [slice(0, 2), np.array([2, 3])]
    _, states = predict_on_rows([a, b], rows, 4, _obs(4))
    _, states = predict_on_rows([a, b], rows, 4, _obs(4), (states[0], 10))
    assert states == (2, 11)  # A called twice from None; B once more from 10
    token = object()
    actions, states = predict_on_rows([a, b], rows, 4, _obs(4), (token, 5), skip=[True, False])
    assert states[0] is token and states[1] == 6 and len(a.seen) == 2
    np.testing.assert_array_equal(actions[:, 0], [0.0, 0.0, 2.5, 3.5])


def test_a_per_row_recurrent_state_is_routed_and_gathered_by_row() -> None:
    """A state with one row per batch row (the expert's ``u1``), split by the selectors and
    gathered back with scatter_rows: each row accumulates its own observations with its
    policy's offset (A: +100 on rows 3, 1; B: +200 on rows 0, 2), and an episode start resets
    only its row."""
    pols, rows = [_Accumulate(100.0), _Accumulate(200.0)], [np.array([3, 1]), slice(0, 3, 2)]
    u1 = np.zeros((4, 1))
    for start in (None, np.array([False, True, False, False])):
        _, parts = predict_on_rows(pols, rows, 4, _obs(4), [u1[r] for r in rows], start)
        u1 = scatter_rows(np.full((4, 1), np.nan), rows, parts, "state")
    # row 0: B twice, 2 (0.5 + 200); row 1: A, reset on the 2nd call, 1.5 + 100 once;
    # row 2: B twice, 2 (2.5 + 200); row 3: A twice, 2 (3.5 + 100)
    np.testing.assert_array_equal(u1[:, 0], [401.0, 101.5, 405.0, 207.0])  # exact in float64


def test_wrong_shapes_and_lengths_are_value_errors() -> None:
    """A policy returning other than one action per row of its own is a ValueError naming
    it (one action for two rows is not broadcast); selectors, states or skip flags of
    another length than the policies are refused before any policy is asked."""
    good, bad = _Fixed(np.zeros((2, 1))), _Fixed(np.zeros((3, 1)))
    rows = [slice(0, 2), np.array([2, 3])]
    with pytest.raises(ValueError, match=r"action of policy 1 has shape \(3, 1\)"):
        predict_on_rows([good, bad], rows, 4, _obs(4))
    with pytest.raises(ValueError, match="policy 1"):
        predict_on_rows([good, _Fixed(np.zeros(1))], rows, 4, _obs(4))
    flat, _ = predict_on_rows([good, _Fixed([[1.0, 2.0]])], rows, 4, _obs(4))
    np.testing.assert_array_equal(flat[:, 0], [0.0, 0.0, 1.0, 2.0])  # any shape of 2 values
    calls = good.calls
    with pytest.raises(ValueError, match="per policy"):
        predict_on_rows([good, good], rows[:1], 4, _obs(4))
    with pytest.raises(ValueError, match="per policy"):
        predict_on_rows([good, good], rows, 4, _obs(4), [None])
    with pytest.raises(ValueError, match="per policy"):
        predict_on_rows([good, good], rows, 4, _obs(4), skip=[False])
    assert good.calls == calls
    with pytest.raises(ValueError, match=r"state 1 has shape \(3,\)"):
        scatter_rows(np.zeros(4), rows, [np.zeros(2), np.zeros(3)], "state")
    with pytest.raises(ValueError, match="one state per row selector"):
        scatter_rows(np.zeros(4), rows, [np.zeros(2)], "state")


def test_the_split_policies_and_the_residuals_experts_refuse_a_wrong_shaped_action() -> None:
    """The users of predict_on_rows raise its ValueError: the evaluation's split policies
    (which raised one before, from a reshape) and the residual agent's experts on rows (whose
    single action for two rows was broadcast before)."""
    from agents.evaluation.batch_rollout import BlockSplitPolicy, RowSplitPolicy
    from agents.policies.residual import ResidualPolicy

    good, bad = _Fixed(np.zeros((2, 1))), _Fixed(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="action of policy 1"):
        RowSplitPolicy([good, bad], [np.array([0, 1]), np.array([2, 3])], 4).predict(_obs(4))
    with pytest.raises(ValueError, match="action of policy 1"):
        BlockSplitPolicy([good, bad], [2, 2]).predict(_obs(4))
    inner, rows = _Fixed(np.zeros((4, 1))), [np.array([0, 1]), np.array([2, 3])]
    parts = [ResidualPolicy(inner, 0.5, _Fixed(np.zeros((1, 1))), 4.0) for _ in rows]
    merged = ResidualPolicy.on_rows(parts, rows, 4)
    assert merged is not None
    with pytest.raises(ValueError, match=r"action of policy 0 has shape \(1, 1\)"):
        merged.predict(_obs(4))
    assert inner.calls == 0  # refused before the inner model is asked
