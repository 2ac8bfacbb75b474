"""Physical parameters of the Pendubot and of the exosystem.

Frozen dataclasses, validated on construction. They are plain data: the model functions in
:mod:`pendubot_env.model` take them as arguments, the environment takes them in its
constructor, and a controller keeps its own copy as its *nominal* model, separate from the
plant's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

from pendubot_env.validation import check_mapping, check_real

__all__ = ["ExosystemParams", "PendubotParams"]


@dataclass(frozen=True)
class PendubotParams:
    """Physical parameters of the Pendubot (SI units).

    Defaults are the values of the paper's Section V (Rivera, Loukianov et al.). Link 1 is
    actuated at the shoulder; link 2 is passive.

    Parameters
    ----------
    m1, m2 : float
        Link masses, kg. Must be > 0.
    l1, l2 : float
        Link lengths, m. Must be > 0. ``l2`` does not enter the dynamics (only ``lc2`` does);
        it is used for drawing and for the tip position.
    lc1, lc2 : float
        Distance from each joint to the centre of mass of its link, m. ``0 <= lc_i <= l_i``.
    I1, I2 : float
        Moments of inertia of each link about its centroid, kg m^2. Must be > 0.
    g : float
        Gravitational acceleration, m/s^2. Must be >= 0.
    mu1, mu2 : float
        Viscous friction coefficients of the shoulder and elbow, N m s/rad. Must be >= 0.
        The paper does not give them; its results are reproduced with 0.
    coulomb1, coulomb2 : float
        Coulomb (dry) friction torque magnitudes, N m: ``F_i += coulomb_i * sign(dq_i)``.
        Must be >= 0. Default 0.
    tau_max : float
        Shoulder torque limit, N m. Must be > 0. The environment saturates the torque at
        ``+-tau_max``.

    Raises
    ------
    ValueError
        If a field is non-finite or outside its range; the message names the field.
    TypeError
        If a field is not a real number.

    Examples
    --------
    >>> from pendubot_env import PendubotParams
    >>> p = PendubotParams()
    >>> p.m1
    0.829
    >>> heavier = p.scaled(m2=1.2)
    >>> round(heavier.m2, 4)
    0.408
    """

    m1: float = 0.829
    m2: float = 0.340
    l1: float = 0.203
    l2: float = 0.384
    lc1: float = 0.155
    lc2: float = 0.164
    I1: float = 0.00545
    I2: float = 0.00047
    g: float = 9.81
    mu1: float = 0.0
    mu2: float = 0.0
    coulomb1: float = 0.0
    coulomb2: float = 0.0
    tau_max: float = 4.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_real(getattr(self, f.name), f.name))
        for name in ("m1", "m2", "l1", "l2", "I1", "I2", "tau_max"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("g", "mu1", "mu2", "coulomb1", "coulomb2", "lc1", "lc2"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.lc1 > self.l1:
            raise ValueError(f"lc1 must be in [0, l1] = [0, {self.l1}], got {self.lc1}")
        if self.lc2 > self.l2:
            raise ValueError(f"lc2 must be in [0, l2] = [0, {self.l2}], got {self.lc2}")
        # det D(q2) = theta1 theta2 - (theta2 + theta3 cos q2)^2 + 2 theta2 theta3 cos q2 is
        # smallest at cos^2 q2 = 1, where (written without cancellation) it equals
        # m2 lc2^2 (m1 lc1^2 + I1) + I2 (m1 lc1^2 + m2 l1^2 + I1) > 0. The kernels compute it
        # with cancellation, so refuse parameters for which it is below float64's resolution.
        m1, m2, l1, lc1, lc2 = self.m1, self.m2, self.l1, self.lc1, self.lc2
        a = m1 * lc1 * lc1 + self.I1
        det_min = m2 * lc2 * lc2 * a + self.I2 * (a + m2 * l1 * l1)
        th1 = a + m2 * (l1 * l1 + lc2 * lc2) + self.I2
        th2 = m2 * lc2 * lc2 + self.I2
        gravity = (m1 * lc1 + m2 * l1) * self.g
        if not all(math.isfinite(v) for v in (det_min, th1 * th2, gravity, m2 * l1 * lc2)):
            raise ValueError(
                "m1, m2, l1, lc1, lc2, I1, I2, g: the model's coefficients (theta) overflow "
                "float64; use SI values of physical size"
            )
        rel = det_min / (th1 * th2)
        if not rel >= 1e-9:
            raise ValueError(
                f"m1, m2, l1, lc1, lc2, I1, I2 make the mass matrix numerically singular: "
                f"min det D / (D11 D22) = {rel:.3g} must be >= 1e-9 (an inertia or a mass "
                f"many orders of magnitude larger than the others?)"
            )

    @cached_property
    def theta(self) -> tuple[float, float, float, float, float]:
        """Lumped inertial and gravity coefficients ``(theta1, ..., theta5)``.

        .. math::
            \\theta_1 = m_1 l_{c1}^2 + m_2 (l_1^2 + l_{c2}^2) + I_1 + I_2,\\quad
            \\theta_2 = m_2 l_{c2}^2 + I_2,\\quad
            \\theta_3 = m_2 l_1 l_{c2},

            \\theta_4 = (m_1 l_{c1} + m_2 l_1) g,\\quad \\theta_5 = m_2 l_{c2} g,

        so that ``D11 = theta1 + 2 theta3 cos q2``, ``D12 = theta2 + theta3 cos q2``,
        ``D22 = theta2``, ``G1 = theta4 cos q1 + theta5 cos(q1 + q2)``,
        ``G2 = theta5 cos(q1 + q2)`` (the paper's Section II, regrouped).
        """
        m1, m2, l1, lc1, lc2 = self.m1, self.m2, self.l1, self.lc1, self.lc2
        return (
            m1 * lc1**2 + m2 * (l1**2 + lc2**2) + self.I1 + self.I2,
            m2 * lc2**2 + self.I2,
            m2 * l1 * lc2,
            (m1 * lc1 + m2 * l1) * self.g,
            m2 * lc2 * self.g,
        )

    @cached_property
    def coefficients(self) -> tuple[float, ...]:
        """All coefficients the compiled kernels need, as a flat tuple of floats.

        ``(theta1, theta2, theta3, theta4, theta5, mu1, mu2, coulomb1, coulomb2)``.
        """
        return (*self.theta, self.mu1, self.mu2, self.coulomb1, self.coulomb2)

    def replace(self, **changes: float) -> PendubotParams:
        """Return a copy with some fields replaced (validated like the constructor)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown PendubotParams field(s): {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def scaled(self, **factors: float) -> PendubotParams:
        """Return a copy with some fields multiplied by the given factors.

        ``p.scaled(m2=1.2, I2=0.8)`` is ``p.replace(m2=1.2 * p.m2, I2=0.8 * p.I2)``.
        """
        unknown = set(factors) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown PendubotParams field(s): {sorted(unknown)}")
        changes = {}
        for name, factor in factors.items():
            factor = check_real(factor, f"factor for {name}")
            changes[name] = factor * getattr(self, name)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """The fields as a plain dict (JSON-serialisable)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: object, *, complete: bool = True) -> PendubotParams:
        """The inverse of :meth:`to_dict`, for configurations read from files.

        Parameters
        ----------
        data : mapping of str to float
            Field values.
        complete : bool
            If True (default), every field must be present (a truncated file is an error
            rather than silently taking the paper's values); if False, missing fields take
            their defaults.

        Raises
        ------
        TypeError
            If ``data`` is not a mapping with string keys, or a value is not a real number.
        ValueError
            If a key is unknown, a field is missing (``complete=True``) or out of range.
        """
        return cls(**check_mapping(data, "PendubotParams data", _field_names(cls), complete))


def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@dataclass(frozen=True)
class ExosystemParams:
    """Parameters of the exosystem that generates the reference (paper, Section III).

    The exosystem is the harmonic oscillator ``dw/dt = S w`` with ``S = [[0, alpha],
    [-alpha, 0]]`` and the reference is ``r = w2``. Its state stays on the circle of radius
    ``amplitude``: ``w(t) = amplitude * (sin(alpha t + phase), cos(alpha t + phase))``.

    Parameters
    ----------
    alpha : float
        Angular frequency of the reference, rad/s. Must be > 0. Paper: 0.3.
    amplitude : float
        Amplitude of the reference, rad. Must be in (0, pi/2) (the output must stay in the
        paper's admissible region ``|q2| < pi/2``). Paper: 1.0.
    """

    alpha: float = 0.3
    amplitude: float = 1.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_real(getattr(self, f.name), f.name))
        if self.alpha <= 0.0:
            raise ValueError(f"alpha must be > 0 rad/s, got {self.alpha}")
        if not 0.0 < self.amplitude < math.pi / 2:
            raise ValueError(f"amplitude must be in (0, pi/2) rad, got {self.amplitude}")

    def to_dict(self) -> dict[str, float]:
        """The fields as a plain dict (JSON-serialisable)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def replace(self, **changes: float) -> ExosystemParams:
        """Return a copy with some fields replaced (validated like the constructor)."""
        check_mapping(changes, "ExosystemParams changes", _field_names(type(self)), False)
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, data: object, *, complete: bool = True) -> ExosystemParams:
        """The inverse of :meth:`to_dict`; errors as for :meth:`PendubotParams.from_dict`."""
        return cls(**check_mapping(data, "ExosystemParams data", _field_names(cls), complete))
