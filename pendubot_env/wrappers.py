r"""Perturbations of ``PendubotTrack-v0`` for robustness tests: Gymnasium wrappers.

Each wrapper adds one perturbation that a controller designed on the nominal model does not
know about; they compose (wrap one in another) and are seeded from the ``reset`` seed. The
plant's own parameters (mass, inertia, friction, ... different from a controller's nominal
model) need no wrapper: pass them to the constructor, ``gym.make("PendubotTrack-v0",
params=PendubotParams().scaled(m2=1.3, mu1=...))``; :class:`DomainRandomization` draws them
anew for every episode.

=============================  =========================================================
Wrapper                        Perturbation
=============================  =========================================================
:class:`ObservationNoise`      ``obs + N(0, diag(std^2))``, per component (measurement)
:class:`TorqueNoise`           ``tau + N(0, std^2)`` N m, every control period
:class:`ActuatorLag`           first-order lag ``T dtau/dt = tau_cmd - tau`` of the motor
:class:`InputDelay`            the action of ``steps`` control periods ago is applied
:class:`TorquePulses`          shoulder-torque pulses at random times, amplitudes, durations
:class:`DomainRandomization`   plant parameters drawn per episode (scale factors or values)
:class:`ReferenceVariation`    ``alpha``, amplitude and phase of the reference per episode
=============================  =========================================================

Semantics
---------
* The action path: the policy's action goes from the outermost wrapper inwards, each action
  wrapper transforming it, and the env finally saturates ``tau = tau_max clip(a, -1, 1)``.
  The torque perturbations therefore act on the motor command and are bounded by the motor's
  limit, as on a real drive (a pulse of 4 N m does nothing while the controller is already
  saturated the same way). They are *matched*: they enter where the control does (the
  shoulder). ``info["torque"]`` is the torque actually applied.
* Observation noise perturbs what the policy sees only; ``info["state"]``, the reward and the
  termination use the true state. The noisy observation is clipped to the observation space.
* Randomness: every wrapper owns a ``numpy.random.Generator`` (``self.rng``). ``reset(seed=s)``
  re-creates it from ``SeedSequence(s, spawn_key=(tag,))`` with a tag per wrapper class, so that
  two different wrappers in one stack draw independent streams and a seeded run is exactly
  reproducible; the first unseeded reset spawns it from the env's ``np_random`` (which is
  left untouched); later unseeded resets continue the stream.
* The array-level processes (:class:`ObservationNoiseProcess`, :class:`TorqueNoiseProcess`,
  :class:`ActuatorLagProcess`, :class:`InputDelayProcess`, :class:`TorquePulseProcess`) hold
  the arithmetic for ``N`` rows at once, with per-row levels; the wrappers run them with one
  row, and the batched robustness sweep (:mod:`agents.evaluation.robustness`) with many, so
  both follow the very same semantics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import as_float_array, check_int, check_positive, check_seed

__all__ = [
    "ActuatorLag",
    "ActuatorLagProcess",
    "DomainRandomization",
    "InputDelay",
    "InputDelayProcess",
    "ObservationNoise",
    "ObservationNoiseProcess",
    "ReferenceVariation",
    "TorqueNoise",
    "TorqueNoiseProcess",
    "TorquePulseProcess",
    "TorquePulses",
]

FloatArray = NDArray[np.float64]
_FIELDS = tuple(PendubotParams.__dataclass_fields__)


def _nonneg_array(value: ArrayLike, name: str) -> FloatArray:
    arr = as_float_array(value, name)
    if np.any(arr < 0.0):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return arr


def _rows(arr: FloatArray, n: int, name: str, tail: tuple[int, ...] = ()) -> FloatArray:
    """``arr`` if it broadcasts as a scalar, a ``tail`` vector or one row per row of ``n``.

    Returned as is (arithmetic broadcasts it); a ``ValueError`` otherwise.
    """
    if arr.ndim == 0 or arr.shape == tail or arr.shape == (n, *tail):
        return arr
    if arr.shape == (n, 1) and tail:
        return arr
    shapes = " or ".join(str(s) for s in ((), tail, (n, *tail)))
    raise ValueError(f"{name} must have shape {shapes}, got {arr.shape}")


def _range_arg(value: object, name: str, low: float, high: float) -> tuple[float, float]:
    """A float ``v`` as ``(v, v)`` or a pair ``(lo, hi)``, with ``low <= lo <= hi <= high``."""
    if isinstance(value, int | float | np.floating | np.integer) and not isinstance(value, bool):
        lo = hi = float(value)
    else:
        try:
            lo, hi = (float(v) for v in value)  # type: ignore[attr-defined]
        except (TypeError, ValueError):
            raise TypeError(
                f"{name} must be a float or a pair (low, high), got {value!r}"
            ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi <= high):
        raise ValueError(
            f"{name} must satisfy {low:g} <= low <= high <= {high:g} (finite), got {value!r}"
        )
    return lo, hi


# ============================================================ array-level processes
class ObservationNoiseProcess:
    """Additive Gaussian measurement noise, independent per component and per step.

    Parameters
    ----------
    std : array_like, shape (), (6,) or (N, 6)
        Standard deviations of the noise on ``(q1, q2, dq1, dq2, w1, w2)`` (rad, rad, rad/s,
        rad/s, rad, rad), >= 0; one row per batch row for a batched sweep.
    """

    def __init__(self, std: ArrayLike) -> None:
        self.std = _nonneg_array(std, "std")
        if self.std.ndim > 2 or (self.std.ndim >= 1 and self.std.shape[-1] not in (1, 6)):
            raise ValueError(f"std must have shape (), (6,) or (N, 6), got {self.std.shape}")

    def apply(self, obs: ArrayLike, rng: np.random.Generator) -> FloatArray:
        """``obs + std * N(0, 1)``: ``obs`` of shape (N, 6), returns float64 (N, 6)."""
        o = np.asarray(obs, dtype=np.float64)
        std = _rows(self.std, o.shape[0], "std", (6,))
        return o + std * rng.standard_normal(o.shape)


class TorqueNoiseProcess:
    """White Gaussian torque noise, one sample per control period (held over the period).

    Parameters
    ----------
    std : array_like, shape () or (N,)
        Standard deviation, N m (>= 0).
    """

    def __init__(self, std: ArrayLike) -> None:
        self.std = _nonneg_array(std, "std")
        if self.std.ndim > 1:
            raise ValueError(f"std must have shape () or (N,), got {self.std.shape}")

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        """Noise torques for ``n`` rows, N m, shape (n,)."""
        return _rows(self.std, n, "std") * rng.standard_normal(n)


class ActuatorLagProcess:
    r"""First-order actuator lag ``T d(tau)/dt = tau_cmd - tau`` with a held command.

    Over one control period the command ``u`` (clipped to [-1, 1], in units of ``tau_max``)
    is held and the actuator output relaxes exponentially from its value ``y`` at the start of
    the period. The env holds one torque per period, so the wrapper applies the output's
    *mean over the period* (the same impulse as the exact lagged torque), and carries the
    output at the period's end to the next one:

    .. math::
        \bar y = u + (y - u)\,\frac{T}{dt}\,(1 - e^{-dt/T}),\qquad
        y^+ = u + (y - u)\,e^{-dt/T}.

    ``T = 0`` is no lag. The output starts at 0 (the env's torque after reset is 0).

    Parameters
    ----------
    time_constant : array_like, shape () or (N,)
        ``T``, s (>= 0).
    dt : float
        Control period, s (> 0).
    """

    def __init__(self, time_constant: ArrayLike, dt: float) -> None:
        self.time_constant = _nonneg_array(time_constant, "time_constant")
        if self.time_constant.ndim > 1:
            raise ValueError(
                f"time_constant must have shape () or (N,), got {self.time_constant.shape}"
            )
        self.dt = check_positive(dt, "dt")
        T = self.time_constant
        # a subnormal T overflows dt / T to inf: exp(-inf) = 0, the no-lag limit, as wanted
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            decay = np.where(T > 0.0, np.exp(-self.dt / np.where(T > 0, T, 1.0)), 0.0)
            mean = np.where(T > 0.0, T / self.dt * (1.0 - decay), 0.0)
        self._decay, self._mean = decay, mean
        self.y = np.zeros(0)

    def reset(self, n: int) -> None:
        """Output 0 for ``n`` rows."""
        self.y = np.zeros(n)

    def apply(self, u: ArrayLike) -> FloatArray:
        """The torque (in units of ``tau_max``) to hold over this period, shape (N,)."""
        u = np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0)
        n = u.shape[0]
        if self.y.shape != (n,):
            raise RuntimeError("ActuatorLagProcess.reset(n) must be called first")
        d = self.y - u
        out = u + d * _rows(self._mean, n, "time_constant")
        self.y = u + d * _rows(self._decay, n, "time_constant")
        return out


class InputDelayProcess:
    """Pure input delay of a whole number of control periods.

    The action applied over period ``k`` is the one computed at period ``k - steps``; during
    the first ``steps`` periods of an episode the action is 0 (no torque).

    Parameters
    ----------
    steps : int or array_like of int, shape () or (N,)
        Delay in control periods (>= 0); ``steps * dt`` seconds.
    """

    def __init__(self, steps: ArrayLike) -> None:
        arr = np.asarray(steps)
        if arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.integer):
            raise TypeError(f"steps must be an integer or an array of integers, got {steps!r}")
        if arr.ndim > 1 or np.any(arr < 0):
            raise ValueError(f"steps must be >= 0 with shape () or (N,), got {steps!r}")
        self.steps = arr.astype(np.int64)
        self._buf = np.zeros((1, 0))
        self._k = 0

    def reset(self, n: int) -> None:
        """Empty (all-zero) history for ``n`` rows."""
        self._buf = np.zeros((int(self.steps.max(initial=0)) + 1, n))
        self._k = 0

    def apply(self, u: ArrayLike) -> FloatArray:
        """Store this period's action ``u`` (N,) and return the delayed one (N,)."""
        u = np.asarray(u, dtype=np.float64)
        n = u.shape[0]
        if self._buf.shape[1] != n:
            raise RuntimeError("InputDelayProcess.reset(n) must be called first")
        size = self._buf.shape[0]
        self._buf[self._k % size] = u
        d = np.broadcast_to(self.steps, (n,))
        out = self._buf[(self._k - d) % size, np.arange(n)]
        self._k += 1
        return np.where(self._k > d, out, 0.0)


class TorquePulseProcess:
    """Torque disturbance pulses on the shoulder at random times.

    Pulses start as a Poisson process of rate ``rate`` (one more cannot start while one is
    on): in each control period without a pulse, one starts with probability
    ``1 - exp(-rate dt)``. A pulse has a random sign, a magnitude ``~ U(amplitude)`` and a
    length ``~ U(duration)`` rounded to whole periods (at least one).

    Parameters
    ----------
    rate : float
        Mean number of pulses per second (>= 0).
    amplitude : float or (low, high) of array_like, shape () or (N,)
        Pulse magnitude, N m (>= 0); a float is a fixed magnitude.
    duration : float or (low, high)
        Pulse length, s (> 0).
    dt : float
        Control period, s.
    """

    def __init__(
        self,
        rate: float,
        amplitude: ArrayLike | tuple[ArrayLike, ArrayLike],
        duration: float | tuple[float, float],
        dt: float,
    ) -> None:
        self.rate = check_positive(rate, "rate", strict=False)
        if isinstance(amplitude, tuple):
            if len(amplitude) != 2:
                raise ValueError("amplitude must be a value or a pair (low, high)")
            lo, hi = (_nonneg_array(a, "amplitude") for a in amplitude)
        else:
            lo = hi = _nonneg_array(amplitude, "amplitude")
        if lo.ndim > 1 or hi.ndim > 1 or np.any(lo > hi):
            raise ValueError("amplitude must be (low, high) with low <= high, shape () or (N,)")
        self.amplitude = (lo, hi)
        self.dt = check_positive(dt, "dt")
        self.duration = _range_arg(duration, "duration", 0.0, math.inf)
        if self.duration[0] <= 0.0:
            raise ValueError(f"duration must be > 0 s, got {duration!r}")
        self._p = 1.0 - math.exp(-self.rate * self.dt)
        self.remaining = np.zeros(0, dtype=np.int64)
        self.current = np.zeros(0)

    def reset(self, n: int) -> None:
        """No pulse on, for ``n`` rows."""
        self.remaining = np.zeros(n, dtype=np.int64)
        self.current = np.zeros(n)

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        """The disturbance torque over this period, N m, shape (n,)."""
        if self.remaining.shape != (n,):
            raise RuntimeError("TorquePulseProcess.reset(n) must be called first")
        u = rng.random((4, n))  # start?, sign, magnitude, length: fixed draws per period
        start = (self.remaining == 0) & (u[0] < self._p)
        lo, hi = _rows(self.amplitude[0], n, "amplitude"), _rows(self.amplitude[1], n, "amplitude")
        mag = lo + (hi - lo) * u[2]
        d_lo, d_hi = self.duration
        length = np.maximum(1, np.rint((d_lo + (d_hi - d_lo) * u[3]) / self.dt)).astype(np.int64)
        self.current = np.where(start, np.where(u[1] < 0.5, -mag, mag), self.current)
        self.remaining = np.where(start, length, self.remaining)
        out = np.where(self.remaining > 0, self.current, 0.0)
        self.remaining = np.maximum(self.remaining - 1, 0)
        return out


# ================================================================== wrappers
def _action_array(action: Any) -> FloatArray:
    """The env's action check: a finite float array of shape (1,) (float64 copy)."""
    try:
        arr = np.array(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be a float array of shape (1,), got {action!r}") from None
    if arr.shape != (1,):
        raise ValueError(f"action must have shape (1,), got shape {arr.shape}")
    if not np.isfinite(arr[0]):
        raise ValueError(f"action must be finite, got {arr[0]}")
    return arr


class _SeededWrapper(gym.Wrapper[NDArray[np.float32], NDArray[np.float32], Any, Any]):
    """A wrapper with its own generator, (re-)created on ``reset`` (module docstring)."""

    _TAG = 0

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        if not isinstance(env, gym.Env):
            raise TypeError(f"env must be a gymnasium.Env, got {type(env).__name__}")
        for attr in ("dt", "tau_max"):
            if not hasattr(env.unwrapped, attr):
                raise TypeError(f"env.unwrapped must be a PendubotTrack env (no {attr!r})")
        super().__init__(env)
        self._base: Any = env.unwrapped  # cached: .unwrapped walks the whole wrapper chain
        self.rng: np.random.Generator | None = None

    def _seed(self, seed: int | None) -> np.random.Generator:
        seed = check_seed(seed)
        if seed is not None:
            self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(self._TAG,)))
        elif self.rng is None:
            base = self._base.np_random
            try:
                self.rng = base.spawn(1)[0]
            except (TypeError, AttributeError, ValueError):  # a Generator without a SeedSequence
                self.rng = np.random.default_rng(int(base.integers(2**63)))
        return self.rng

    @property
    def _dt(self) -> float:
        return float(self._base.dt)

    @property
    def _tau_max(self) -> float:
        return float(self._base.tau_max)


class ObservationNoise(_SeededWrapper):
    """Gaussian measurement noise on the observation, per component.

    Parameters
    ----------
    env : gymnasium.Env
        A ``PendubotTrack`` env (possibly wrapped).
    std : float or array_like, shape (6,)
        Noise standard deviations on ``(q1, q2, dq1, dq2, w1, w2)`` in (rad, rad, rad/s,
        rad/s, rad, rad); a float applies to all six. Use 0 on ``w`` for a reference that is
        generated in software.

    Notes
    -----
    The noisy observation ``obs + std N(0, I)`` is clipped to the observation space and cast
    to float32; ``info["observation_noise"]`` holds the noise added (float64, shape (6,)).
    """

    _TAG = 1

    def __init__(self, env: gym.Env[Any, Any], std: ArrayLike) -> None:
        super().__init__(env)
        std_arr = _nonneg_array(std, "std")
        if std_arr.shape not in ((), (6,)):
            raise ValueError(f"std must be a float or have shape (6,), got {std_arr.shape}")
        self.std = np.broadcast_to(std_arr, (6,)).copy()
        self._process = ObservationNoiseProcess(self.std)

    def _noisy(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        assert self.rng is not None
        noisy = self._process.apply(obs[None], self.rng)[0]
        info["observation_noise"] = noisy - obs
        space: Any = self.observation_space
        return np.clip(noisy, space.low, space.high).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset the env and the noise generator; the first observation is noisy too."""
        check_seed(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self._seed(seed)
        return self._noisy(obs, info), info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env; return the observation with noise."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._noisy(obs, info), reward, terminated, truncated, info


class _ActionWrapper(_SeededWrapper):
    """Base of the wrappers that transform the action (reset order: env first, then state)."""

    _INFO_KEY = ""

    def _reset_state(self) -> None:
        raise NotImplementedError

    def _transform(self, action: FloatArray) -> FloatArray:
        raise NotImplementedError

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset the env, this wrapper's generator and its state."""
        check_seed(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self._seed(seed)
        self._reset_state()
        return obs, info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        """Transform the action, then step the env."""
        if self.rng is None:
            raise RuntimeError("step() called before reset()")
        a = self._transform(_action_array(action))
        # float64 on purpose: the env takes any float array and no precision is lost
        obs, reward, terminated, truncated, info = self.env.step(cast(Any, a))
        info[self._INFO_KEY] = float(a[0])
        return obs, reward, terminated, truncated, info


class TorqueNoise(_ActionWrapper):
    """White Gaussian noise on the shoulder torque, one sample per control period.

    Parameters
    ----------
    env : gymnasium.Env
    std : float
        Standard deviation, N m (>= 0). It is added to the commanded torque before the motor's
        saturation. ``info["action_with_torque_noise"]`` is the perturbed action.
    """

    _TAG = 2
    _INFO_KEY = "action_with_torque_noise"

    def __init__(self, env: gym.Env[Any, Any], std: float) -> None:
        super().__init__(env)
        self.std = check_positive(std, "std", strict=False)
        self._process = TorqueNoiseProcess(self.std)

    def _reset_state(self) -> None:
        pass

    def _transform(self, action: FloatArray) -> FloatArray:
        assert self.rng is not None
        return action + self._process.sample(1, self.rng) / self._tau_max


class ActuatorLag(_ActionWrapper):
    """First-order lag of the actuator (see :class:`ActuatorLagProcess` for the discretisation).

    Parameters
    ----------
    env : gymnasium.Env
    time_constant : float
        ``T``, s (>= 0; 0 is no lag). ``info["lagged_action"]`` is the applied action.
    """

    _TAG = 3
    _INFO_KEY = "lagged_action"

    def __init__(self, env: gym.Env[Any, Any], time_constant: float) -> None:
        super().__init__(env)
        self.time_constant = check_positive(time_constant, "time_constant", strict=False)
        self._process = ActuatorLagProcess(self.time_constant, self._dt)

    def _reset_state(self) -> None:
        self._process = ActuatorLagProcess(self.time_constant, self._dt)  # dt may have changed
        self._process.reset(1)

    def _transform(self, action: FloatArray) -> FloatArray:
        return self._process.apply(action)


class InputDelay(_ActionWrapper):
    """Pure input delay of ``steps`` control periods (zero torque until the first arrives).

    Parameters
    ----------
    env : gymnasium.Env
    steps : int
        Delay in control periods (>= 0); ``steps * dt`` s. ``info["delayed_action"]`` is the
        applied action.
    """

    _TAG = 4
    _INFO_KEY = "delayed_action"

    def __init__(self, env: gym.Env[Any, Any], steps: int) -> None:
        super().__init__(env)
        self.steps = check_int(steps, "steps", minimum=0)
        self._process = InputDelayProcess(self.steps)

    def _reset_state(self) -> None:
        self._process.reset(1)

    def _transform(self, action: FloatArray) -> FloatArray:
        return self._process.apply(action)


class TorquePulses(_ActionWrapper):
    """Torque disturbance pulses at random times (see :class:`TorquePulseProcess`).

    Parameters
    ----------
    env : gymnasium.Env
    rate : float
        Mean pulses per second (>= 0).
    amplitude : float or (low, high)
        Magnitude, N m (>= 0); the sign is random.
    duration : float or (low, high)
        Length, s (> 0). Default 0.1 s.

    Notes
    -----
    ``info["pulse_torque"]`` is the pulse torque of the period (N m, before saturation);
    ``info["action_with_pulse"]`` the perturbed action.
    """

    _TAG = 5
    _INFO_KEY = "action_with_pulse"

    def __init__(
        self,
        env: gym.Env[Any, Any],
        rate: float,
        amplitude: float | tuple[float, float],
        duration: float | tuple[float, float] = 0.1,
    ) -> None:
        super().__init__(env)
        amp = _range_arg(amplitude, "amplitude", 0.0, math.inf)
        self._process = TorquePulseProcess(rate, amp, duration, self._dt)
        self.rate, self.amplitude, self.duration = self._process.rate, amp, self._process.duration
        self._last = 0.0

    def _reset_state(self) -> None:
        self._process.reset(1)

    def _transform(self, action: FloatArray) -> FloatArray:
        assert self.rng is not None
        pulse = self._process.sample(1, self.rng)
        self._last = float(pulse[0])
        return action + pulse / self._tau_max

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        """Add the pulse torque (if one is on), then step the env."""
        out = super().step(action)
        out[4]["pulse_torque"] = self._last
        return out


class DomainRandomization(_SeededWrapper):
    """Plant parameters drawn anew for every episode (the controller keeps its own model).

    Parameters
    ----------
    env : gymnasium.Env
    scale_ranges : mapping of field name to (low, high), optional
        ``PendubotParams`` fields multiplied by a factor ``~ U(low, high)`` (0 < low <= high),
        e.g. ``{"m2": (0.8, 1.2), "I2": (0.5, 1.5)}``.
    value_ranges : mapping of field name to (low, high), optional
        Fields set to a value ``~ U(low, high)``, e.g. ``{"mu1": (0, 0.05)}`` (friction is 0
        in the nominal model, so scaling it does nothing).
    base : PendubotParams, optional
        The parameters that are scaled (default: the env's constructor ``params``).
    tied : mapping of field name to field name, optional
        Fields scaled by another field's drawn factor (times their own, if they have a scale
        range), e.g. ``{"lc1": "l1"}``: a link drawn 20 % longer has its centre of mass 20 %
        further out, as a scaled link would, so ``lc1 <= l1`` holds for any draw (drawn
        independently, ``l1`` x0.8 and ``lc1`` x1.2 would put the centre of mass beyond the
        link's end). The field it follows must have a scale range and not follow another.

    Notes
    -----
    At ``reset`` the draws (in sorted field order, scale ranges first) give the episode's
    plant, passed to the env as ``options["params"]``; ``info["plant_params"]`` holds it.
    Passing ``options["params"]`` to a randomised env is a ``ValueError``. Ranges whose
    extreme corners give invalid parameters (``lc2 > l2``, say) are refused up front.
    """

    _TAG = 6

    def __init__(
        self,
        env: gym.Env[Any, Any],
        scale_ranges: Mapping[str, tuple[float, float]] | None = None,
        value_ranges: Mapping[str, tuple[float, float]] | None = None,
        base: PendubotParams | None = None,
        tied: Mapping[str, str] | None = None,
    ) -> None:
        super().__init__(env)
        if base is None:
            base = env.unwrapped.params  # type: ignore[attr-defined]
        if not isinstance(base, PendubotParams):
            raise TypeError(f"base must be a PendubotParams, got {type(base).__name__}")
        self.base = base
        self.scale_ranges = self._ranges(scale_ranges, "scale_ranges", 0.0)
        self.value_ranges = self._ranges(value_ranges, "value_ranges", -math.inf)
        both = set(self.scale_ranges) & set(self.value_ranges)
        if both:
            raise ValueError(f"fields {sorted(both)} are in both scale_ranges and value_ranges")
        if any(lo <= 0.0 for lo, _ in self.scale_ranges.values()):
            raise ValueError("scale_ranges factors must be > 0")
        self.tied = self._tied(tied)
        # the corners: every field low, every field high, and lc_i high with l_i low
        for corner in ("low", "high", "lc"):
            try:
                self._params(corner)
            except ValueError as err:
                raise ValueError(f"the ranges allow invalid parameters: {err}") from None
        self.last_params = base

    @staticmethod
    def _ranges(
        value: Mapping[str, tuple[float, float]] | None, name: str, low: float
    ) -> dict[str, tuple[float, float]]:
        if value is None:
            return {}
        if not isinstance(value, Mapping):
            raise TypeError(f"{name} must be a dict of field -> (low, high)")
        unknown = sorted(set(value) - set(_FIELDS))
        if unknown:
            raise ValueError(f"{name}: unknown PendubotParams field(s) {unknown}")
        return {k: _range_arg(value[k], f"{name}[{k!r}]", low, math.inf) for k in sorted(value)}

    def _tied(self, tied: Mapping[str, str] | None) -> dict[str, str]:
        """``tied`` checked: known fields, each following a scaled field that follows none."""
        if tied is None:
            return {}
        if not isinstance(tied, Mapping) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in tied.items()
        ):
            raise TypeError(f"tied must be a dict of field -> field, got {tied!r}")
        unknown = sorted((set(tied) | set(tied.values())) - set(_FIELDS))
        if unknown:
            raise ValueError(f"tied: unknown PendubotParams field(s) {unknown}")
        for field, source in sorted(tied.items()):
            if field in self.value_ranges:
                raise ValueError(f"tied: {field!r} has a value range (it cannot be scaled)")
            if source not in self.scale_ranges or source in tied:
                raise ValueError(
                    f"tied: {field!r} follows {source!r}, which needs a scale range of its "
                    "own and must not follow another field"
                )
        return {k: tied[k] for k in sorted(tied)}

    def _params(self, corner: str | NDArray[np.float64]) -> PendubotParams:
        def pick(k: str, lo: float, hi: float, i: int) -> float:
            if isinstance(corner, np.ndarray):
                return lo + (hi - lo) * float(corner[i])
            if corner == "lc":
                return hi if k.startswith("lc") else lo
            return lo if corner == "low" else hi

        items = [*self.scale_ranges.items(), *self.value_ranges.items()]
        factors = {k: pick(k, lo, hi, i) for i, (k, (lo, hi)) in enumerate(items)}
        values = {k: factors.pop(k) for k in self.value_ranges}
        for field, source in self.tied.items():
            factors[field] = factors.get(field, 1.0) * factors[source]
        return self.base.scaled(**factors).replace(**values)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Draw the episode's plant, then reset the env with it."""
        opts = dict(options) if options is not None else {}
        if "params" in opts:
            raise ValueError("options['params'] cannot be combined with DomainRandomization")
        rng = self._seed(seed)
        n = len(self.scale_ranges) + len(self.value_ranges)
        params = self._params(rng.random(n))
        opts["params"] = params
        obs, info = self.env.reset(seed=seed, options=opts)
        self.last_params = params
        info["plant_params"] = params
        return obs, info


class ReferenceVariation(_SeededWrapper):
    """The reference's frequency, amplitude and phase drawn anew for every episode.

    Parameters
    ----------
    env : gymnasium.Env
    alpha : float or (low, high), optional
        Exosystem frequency, rad/s (> 0). ``None`` keeps the env's.
    amplitude : float or (low, high), optional
        Reference amplitude, rad, in (0, pi/2). ``None`` keeps the env's.
    phase : float or (low, high), optional
        Initial phase ``phi`` of ``w(0) = A (sin phi, cos phi)``, rad. ``None`` keeps the
        env's own random phase (``phase_range``).

    Notes
    -----
    Passed to the env as ``options["exo"]`` (and ``options["exo_state"]`` for a phase);
    passing ``options["exo"]`` too is a ``ValueError``, and so is ``options["exo_state"]``
    when the amplitude or the phase is drawn. ``info["exo_params"]`` holds the
    episode's :class:`~pendubot_env.params.ExosystemParams`. The policy is not told: one
    designed for another ``alpha`` keeps its own (that is the test).
    """

    _TAG = 7

    def __init__(
        self,
        env: gym.Env[Any, Any],
        *,
        alpha: float | tuple[float, float] | None = None,
        amplitude: float | tuple[float, float] | None = None,
        phase: float | tuple[float, float] | None = None,
    ) -> None:
        super().__init__(env)
        self.alpha = None if alpha is None else _range_arg(alpha, "alpha", 0.0, math.inf)
        if self.alpha is not None and self.alpha[0] <= 0.0:
            raise ValueError(f"alpha must be > 0 rad/s, got {alpha!r}")
        self.amplitude = None
        if amplitude is not None:
            self.amplitude = _range_arg(amplitude, "amplitude", 0.0, math.pi / 2)
            if self.amplitude[0] <= 0.0 or self.amplitude[1] >= math.pi / 2:
                raise ValueError(f"amplitude must be in (0, pi/2) rad, got {amplitude!r}")
        self.phase = None if phase is None else _range_arg(phase, "phase", -math.inf, math.inf)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Draw the episode's exosystem, then reset the env with it."""
        opts = dict(options) if options is not None else {}
        if "exo" in opts or (
            "exo_state" in opts and (self.phase is not None or self.amplitude is not None)
        ):
            key = "exo" if "exo" in opts else "exo_state"
            raise ValueError(f"options[{key!r}] cannot be combined with ReferenceVariation")
        rng = self._seed(seed)
        u = rng.random(3)
        base: ExosystemParams = self._base.exo
        changes = {}
        if self.alpha is not None:
            changes["alpha"] = self.alpha[0] + (self.alpha[1] - self.alpha[0]) * u[0]
        if self.amplitude is not None:
            lo, hi = self.amplitude
            changes["amplitude"] = lo + (hi - lo) * u[1]
        exo = base.replace(**changes)
        opts["exo"] = exo
        if self.phase is not None:
            phi = self.phase[0] + (self.phase[1] - self.phase[0]) * u[2]
            opts["exo_state"] = (exo.amplitude * math.sin(phi), exo.amplitude * math.cos(phi))
        obs, info = self.env.reset(seed=seed, options=opts)
        info["exo_params"] = exo
        return obs, info
