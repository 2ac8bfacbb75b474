"""``python -m benchmarks.error_anatomy``: the parts of a policy's tracking error on the paper's
start. The expert's row has the figures the docs give for it, measured by the suite's
metrics (a zero mean, 1.98e-4 rad, all of it below 0.2 Hz, a torque TV of 0.32 N m/s); the
shares add up as their definitions say; a falling policy is a row without numbers."""

from __future__ import annotations

import pytest

from benchmarks.error_anatomy import anatomy, table


def test_the_experts_error_is_small_slow_and_centred():
    """Tolerances: RMS within 1 % of the expert's documented 1.98e-4 rad (the figure is given
    to three digits); the offset below 1e-3 of the error's power (its mean is -3e-6 rad);
    the power below 0.2 Hz above 0.99 (the reference's 0.048 Hz and its harmonics); the
    torque TV within 0.005 of 0.32 N m/s (two digits given)."""
    row = anatomy("expert")
    assert not row["terminated"]
    assert row["rms_error"] == pytest.approx(1.98e-4, rel=0.01)
    assert row["offset_share"] < 1e-3 and row["low_share"] > 0.99 and row["high_share"] < 1e-3
    assert abs(row["torque_tv_per_s"] - 0.32) < 0.005
    # the definitions: mean^2 + std^2 = RMS^2, so the offset share is mean^2 / RMS^2
    assert row["mean_error"] ** 2 + row["error_std"] ** 2 == pytest.approx(row["rms_error"] ** 2)
    assert row["offset_share"] == pytest.approx(row["mean_error"] ** 2 / row["rms_error"] ** 2)
    assert "| expert | -" in table([row])  # a negative mean, printed with its sign


def test_a_policy_that_falls_has_no_numbers():
    """The zero torque drops the arm from the paper's start within the 30 s."""
    row = anatomy("zero")
    assert row["terminated"] and "rms_error" not in row
    line = table([row]).splitlines()[-1]
    assert line.startswith("| zero | falls |")
