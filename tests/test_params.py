import math

import pytest

from pendubot_env import ExosystemParams, PendubotParams


def test_defaults_are_the_papers_values():
    p = PendubotParams()
    # Section V of the paper
    assert (p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2) == (0.829, 0.340, 0.203, 0.384, 0.155, 0.164)
    assert (p.I1, p.I2, p.g) == (0.00545, 0.00047, 9.81)
    assert p.mu1 == p.mu2 == p.coulomb1 == p.coulomb2 == 0.0
    assert p.tau_max == 4.0


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("m1", 0.0, "m1 must be > 0"),
        ("m2", -1.0, "m2 must be > 0"),
        ("l1", 0.0, "l1 must be > 0"),
        ("I2", -1e-3, "I2 must be > 0"),
        ("tau_max", 0.0, "tau_max must be > 0"),
        ("mu1", -0.1, "mu1 must be >= 0"),
        ("coulomb2", -0.1, "coulomb2 must be >= 0"),
        ("g", -9.81, "g must be >= 0"),
        ("lc1", 0.3, r"lc1 must be in \[0, l1\]"),
        ("lc2", 0.5, r"lc2 must be in \[0, l2\]"),
        ("m1", math.nan, "m1 must be finite"),
        ("I1", math.inf, "I1 must be finite"),
    ],
)
def test_invalid_fields_raise_value_error_naming_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        PendubotParams(**{field: value})


@pytest.mark.parametrize("value", ["1.0", None, True, [1.0]])
def test_non_numbers_raise_type_error(value):
    with pytest.raises(TypeError, match="m1"):
        PendubotParams(m1=value)


def test_frozen_and_hashable():
    p = PendubotParams()
    with pytest.raises(AttributeError):
        p.m1 = 1.0  # type: ignore[misc]
    assert hash(p) == hash(PendubotParams())


def test_scaled_and_replace():
    p = PendubotParams()
    q = p.scaled(m2=1.5, I1=0.5)
    assert q.m2 == pytest.approx(1.5 * 0.340) and q.I1 == pytest.approx(0.5 * 0.00545)
    assert q.m1 == p.m1
    assert p.replace(mu1=0.05).mu1 == 0.05
    with pytest.raises(ValueError, match="unknown PendubotParams field"):
        p.scaled(mass=2.0)
    with pytest.raises(ValueError, match="m2 must be > 0"):
        p.scaled(m2=-1.0)


def test_theta_regroups_the_papers_inertia_terms():
    p = PendubotParams()
    th1, th2, th3, th4, th5 = p.theta
    # D11(q2 = 0) written out from the paper's Section II formula
    d11_0 = p.m1 * p.lc1**2 + p.m2 * (p.l1**2 + p.lc2**2 + 2 * p.l1 * p.lc2) + p.I1 + p.I2
    assert th1 + 2 * th3 == pytest.approx(d11_0, rel=1e-15)
    assert th2 == pytest.approx(p.m2 * p.lc2**2 + p.I2, rel=1e-15)
    assert th4 == pytest.approx(p.m1 * p.g * p.lc1 + p.m2 * p.g * p.l1, rel=1e-15)
    assert th5 == pytest.approx(p.m2 * p.g * p.lc2, rel=1e-15)


def test_exosystem_params_validation():
    assert ExosystemParams().alpha == 0.3 and ExosystemParams().amplitude == 1.0
    with pytest.raises(ValueError, match="alpha must be > 0"):
        ExosystemParams(alpha=0.0)
    with pytest.raises(ValueError, match="amplitude must be in"):
        ExosystemParams(amplitude=2.0)
    with pytest.raises(ValueError, match="alpha must be finite"):
        ExosystemParams(alpha=math.nan)


def test_numerically_singular_mass_matrix_is_refused() -> None:
    """An inertia 1e14 times the others leaves det D below float64's resolution (found by
    hypothesis: the kernels then divided by an exact zero)."""
    with pytest.raises(ValueError, match="numerically singular"):
        PendubotParams(I2=1.26e14)
    with pytest.raises(ValueError, match="numerically singular"):
        PendubotParams(m2=1e12, I2=1e-3, I1=1e-3)


def test_closed_form_of_the_smallest_determinant() -> None:
    """The check's cancellation-free det D at cos^2 q2 = 1 equals det of the model's mass
    matrix there, and det D is smallest there (scanned over q2), to 1e-12 relative."""
    import numpy as np

    from pendubot_env.model import mass_matrix

    p = PendubotParams().scaled(m1=1.7, I2=3.0, lc2=0.9)
    a = p.m1 * p.lc1**2 + p.I1
    closed = p.m2 * p.lc2**2 * a + p.I2 * (a + p.m2 * p.l1**2)
    q2 = np.linspace(-np.pi, np.pi, 721)
    dets = np.linalg.det(mass_matrix(q2, p))
    assert dets.shape == (721,)
    assert dets.min() == pytest.approx(closed, rel=1e-12)
    assert dets[0] == pytest.approx(closed, rel=1e-12)  # q2 = -pi
    assert dets[360] == pytest.approx(closed, rel=1e-12)  # q2 = 0
