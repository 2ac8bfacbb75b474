"""The fields of ``TaskConfig`` are the one definition of the task's settings.

Their specs (unit, description, range: ``FieldSpec``) drive the validation, the env's keyword
arguments (``task_spec``, the signature of ``PendubotTrackEnv``), the table of the env's
docstring and the layout of the kernel record. These tests check each of those against the
fields, so that a field added, renamed or re-ranged in one place cannot leave another behind.
"""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest

from pendubot_env import config as C  # noqa: N812
from pendubot_env.config import RECORD_LAYOUT, TaskConfig, default_text, task_fields
from pendubot_env.env import PendubotTrackEnv, task_spec
from pendubot_env.params import ExosystemParams, PendubotParams

FIELDS = task_fields()
NAMES = [name for name, _, _ in FIELDS]


def test_every_field_has_its_record_constant_at_its_offset():
    """``REC_<NAME>`` is the offset of every record entry, in order and without gaps."""
    offset = 0
    for name, (start, width) in RECORD_LAYOUT.items():
        assert getattr(C, f"REC_{name.upper()}") == start == offset, name
        offset += width
    assert offset == C.REC_SIZE
    assert list(RECORD_LAYOUT)[: len(NAMES)] == NAMES
    assert RECORD_LAYOUT["coefficients"][1] == len(PendubotParams().coefficients)


def test_the_kernel_record_holds_every_field_and_the_task_values():
    config = TaskConfig(dt=0.02, substeps=3, phase_range=(0.5, 1.5), posture_gate=True,
                        tracking_wide_weight=0.25, q1_bound=2.0)  # fmt: skip
    params = PendubotParams(mu1=0.01, coulomb2=0.02, tau_max=3.0)
    exo = ExosystemParams(alpha=0.7, amplitude=0.5)
    rec = config.kernel_record(params, exo)
    assert rec.shape == (C.REC_SIZE,) and rec.dtype == np.float64 and not rec.flags.writeable
    for name in NAMES:
        start, width = RECORD_LAYOUT[name]
        np.testing.assert_array_equal(rec[start : start + width], getattr(config, name), name)
    assert rec[C.REC_SUBSTEP] == config.substep and rec[C.REC_MAX_EPISODE_STEPS] == 1500
    assert (rec[C.REC_TAU_MAX], rec[C.REC_ALPHA], rec[C.REC_AMPLITUDE]) == (3.0, 0.7, 0.5)
    np.testing.assert_array_equal(rec[C.REC_COEFFICIENTS :], params.coefficients)


def test_env_and_task_spec_take_exactly_the_fields_as_keywords():
    for fn in (task_spec, PendubotTrackEnv):
        params = inspect.signature(fn).parameters
        listed = {n: p.default for n, p in params.items() if n in NAMES}
        assert listed == {name: default for name, default, _ in FIELDS}, fn
        assert all(params[n].kind == inspect.Parameter.KEYWORD_ONLY for n in NAMES)
    with pytest.raises(TypeError, match="frobnicate"):
        task_spec(frobnicate=1)
    with pytest.raises(TypeError, match="frobnicate"):
        PendubotTrackEnv(frobnicate=1)
    # every field reaches the config
    changed = {"dt": 0.02, "substeps": 2, "episode_duration": 2.0, "tracking_scale": 0.2,
               "torque_weight": 0.5, "init_angle_range": 0.1, "init_velocity_range": 0.3,
               "phase_range": (1.0, 2.0), "q1_bound": 1.0, "q2_bound": 1.0,
               "tracking_weight": 0.3, "tracking_wide_scale": 0.7, "tracking_wide_weight": 0.2,
               "posture_scale": 0.4, "posture_weight": 0.1, "posture_gate": True}  # fmt: skip
    assert sorted(changed) == sorted(NAMES)  # a new field must be added here too
    env = PendubotTrackEnv(**changed)
    assert dataclasses.asdict(env.config) == changed
    assert task_spec(**changed)[0] == env.config


def test_the_env_docstring_table_is_the_fields():
    doc = PendubotTrackEnv.__doc__ or ""
    assert "{TASK_ARGUMENTS}" not in doc
    rows = [line.strip() for line in doc.splitlines() if line.strip().startswith("| ``")]
    table = {row.split("|")[1].strip().strip("`"): row for row in rows}
    assert list(table) == NAMES
    for name, default, spec in FIELDS:
        cells = [c.strip() for c in table[name].split("|")[1:-1]]
        assert cells == [f"``{name}``", default_text(default), spec.unit, spec.bounds,
                         spec.description]  # fmt: skip


def test_the_config_docstring_lists_every_field():
    doc = TaskConfig.__doc__ or ""
    for name, _, spec in FIELDS:
        assert f"    {name} : " in doc and spec.description in doc, name


#: The ranges of the fields as they were before they were derived from the specs (the
#: behaviour must not change; a new field is added here with its range).
RANGES = {
    "dt": "(0, inf)", "substeps": "[1, inf)", "episode_duration": "(0, inf)",
    "tracking_scale": "(0, inf)", "torque_weight": "[0, inf)", "init_angle_range": "[0, pi/2)",
    "init_velocity_range": "[0, 40]", "phase_range": "finite, low <= high",
    "q1_bound": "(0, pi]", "q2_bound": "(0, pi/2]", "tracking_weight": "[0, inf)",
    "tracking_wide_scale": "(0, inf)", "tracking_wide_weight": "[0, inf)",
    "posture_scale": "(0, inf)", "posture_weight": "[0, inf)", "posture_gate": "True or False",
}  # fmt: skip


def test_the_ranges_are_the_documented_ones():
    assert {name: spec.bounds for name, _, spec in FIELDS} == RANGES
    for name, _, spec in FIELDS:
        if spec.kind in ("real", "int"):
            lo, hi = RANGES[name][0], RANGES[name][-1]
            assert (spec.low_open, spec.high_open or spec.high == math.inf) == (
                lo == "(", hi == ")"), name  # fmt: skip


def _outside(spec):
    """Values just outside a real field's range (the bound itself if it is excluded)."""
    out = []
    if spec.low > -math.inf:
        out.append(spec.low if spec.low_open else spec.low - 1e-9)
    if spec.high < math.inf:
        out.append(spec.high if spec.high_open else spec.high + 1e-9)
    return out


@pytest.mark.parametrize("name", NAMES)
def test_each_field_is_validated_from_its_spec(name):
    spec = dict((n, s) for n, _, s in FIELDS)[name]
    if spec.kind == "bool":
        with pytest.raises(TypeError, match=rf"^{name} must"):
            TaskConfig(**{name: 1})
        return
    if spec.kind == "pair":
        with pytest.raises(TypeError, match=rf"^{name} must"):
            TaskConfig(**{name: 1.0})
        for bad in ((1.0, 0.0), (0.0, math.nan)):
            with pytest.raises(ValueError, match=rf"^{name} must"):
                TaskConfig(**{name: bad})
        return
    bad_values = [*_outside(spec), math.nan]
    if spec.kind == "int":
        bad_values = [int(spec.low) - 1]
        with pytest.raises(TypeError, match=rf"^{name} must"):
            TaskConfig(**{name: 2.0})
    assert bad_values
    for bad in bad_values:
        with pytest.raises(ValueError, match=rf"^{name} must"):
            TaskConfig(**{name: bad})
    with pytest.raises(TypeError, match=rf"^{name} must"):
        TaskConfig(**{name: "1"})
    with pytest.raises(TypeError, match=rf"^{name} must"):
        TaskConfig(**{name: True})


def test_values_on_the_closed_bounds_are_accepted():
    c = TaskConfig(q1_bound=math.pi, q2_bound=C.HALF_PI, init_velocity_range=C.VELOCITY_BOUND,
                   torque_weight=0, init_angle_range=0.0)  # fmt: skip
    assert isinstance(c.torque_weight, float) and c.q1_bound == math.pi
    with pytest.raises(ValueError, match="smaller than q1_bound"):
        TaskConfig(init_angle_range=0.5, q2_bound=0.5)
