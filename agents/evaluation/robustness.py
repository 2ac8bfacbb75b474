r"""``pendubot robustness``: how far each policy keeps tracking under perturbations.

For every *axis* of perturbation (a plant parameter scaled away from the controllers'
nominal model, friction, actuator strength, the reference's frequency/amplitude/phase,
measurement noise, torque noise, actuator lag, input delay, torque pulses) the sweep runs a
grid of *levels*, each from the same initial conditions, for every policy. The policies are
always built on the **nominal** model (:func:`agents.policies.registry.make_policy` with the paper's
parameters and ``alpha = 0.3``); only the plant, the reference or the signal path changes.

A level *tracks* when every one of its episodes tracks: no termination and a steady-state RMS
tracking error (over ``t >= window_start``, as in :mod:`agents.evaluation.metrics`) below
``success_rms`` (default 0.05 rad, :class:`agents.evaluation.metrics.MetricsConfig`). The **score**
of a policy on an axis is the fraction of the axis's levels that track.

Outputs (``--out``, default ``./pendubot_robustness``):

* ``robustness.md`` — the score table (axes x policies) and one table per axis (worst RMS
  per level and policy), with the sweep's definition and its run time;
* ``robustness.csv`` — one row per (policy, axis, level): episodes, terminations, worst and
  median steady-state RMS, worst max error, tracks;
* ``scores.csv`` — one row per (policy, axis): score, passing levels;
* ``<axis>.png`` — worst steady-state RMS error versus level, one line per policy, a cross
  where an episode terminated, the threshold dashed;
* ``sweep.json`` — the sweep's definition (versioned: :data:`SWEEP_VERSION`) and timings;
* ``run_manifest.json`` — the files of the run and its status.

``--out`` must be empty unless ``--overwrite`` is given, which first removes the files of the
previous run's manifest (:class:`agents.outputs.OutputDir`); every file is written
atomically.

Simulation: all the episodes of one policy run in lock step, one ``predict`` call per control
period for all of them (the policy's call is what costs: about 0.5 ms for the expert, against
a few microseconds per batched plant step). Episodes that share a plant are rows of one
:class:`pendubot_env.batch.PendubotBatch` (the single env's kernel: a row equals a single-env
episode); the signal-path perturbations are the array processes of
:mod:`pendubot_env.wrappers`, so the sweep and the Gymnasium wrappers share their semantics,
with one level per row. Every policy sees the same noise and pulse realisations (one seeded
generator per axis).

Example::

    pendubot robustness                                  # all controllers and shipped agents
    pendubot robustness --policy expert --policy linear-regulator --out runs/robust
    pendubot robustness --quick                          # a 12 s, 3-level smoke version
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.evaluation.batch_rollout import (
    ClosedLoopResult,
    Segment,
    policy_on_rows,
    run_closed_loop,
    start_batch,
)
from agents.outputs import OutputDir, atomic_path
from agents.policies.base import Policy
from pendubot_env.batch import PendubotBatch
from pendubot_env.env import OBS_HIGH, OBS_LOW, PendubotTrackEnv
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import check_int, check_mapping, check_positive, check_real
from pendubot_env.wrappers import (
    ActuatorLagProcess,
    InputDelayProcess,
    ObservationNoiseProcess,
    TorqueNoiseProcess,
    TorquePulseProcess,
)

__all__ = [
    "AXIS_KINDS",
    "DEFAULT_SWEEP",
    "QUICK_SWEEP",
    "SWEEP_VERSION",
    "Axis",
    "SweepConfig",
    "SweepResult",
    "load_sweep",
    "run_sweep",
    "write_outputs",
]

FloatArray = NDArray[np.float64]


#: Version of the sweep definition format and of the default sweep. Bump it when a default
#: axis, level, threshold or the meaning of a kind changes: results of different versions
#: are not comparable.
SWEEP_VERSION = 1


#: What an axis's level means, by kind.
AXIS_KINDS: dict[str, str] = {
    "scale": "the plant's fields are the nominal ones times the level",
    "value": "the plant's fields are set to the level",
    "alpha": "reference frequency alpha (rad/s); the policy keeps its design alpha = 0.3",
    "alpha_known": "reference frequency alpha (rad/s); policies are designed for it or told it",
    "amplitude": "reference amplitude (rad); w(0) rescaled to this norm",
    "phase": "initial phase phi of w(0) = (sin phi, cos phi) (rad)",
    "obs_noise": "measurement noise std on q1, q2 (rad); velocities get velocity_noise_ratio x",
    "torque_noise": "white torque noise std (N m), one sample per control period",
    "lag": "actuator first-order time constant (s)",
    "delay": "pure input delay (s, a whole number of control periods)",
    "pulses": "torque pulse magnitude (N m); rate and duration from the sweep",
}


_PLANT_KINDS = ("scale", "value", "alpha", "alpha_known")


_FIELDS = tuple(PendubotParams.__dataclass_fields__)


@dataclass(frozen=True)
class Axis:
    """One perturbation axis of the sweep.

    Parameters
    ----------
    name : str
        Identifier (a file name: letters, digits, ``_`` and ``-``).
    kind : str
        One of :data:`AXIS_KINDS`.
    levels : tuple of float
        The grid, increasing; it should contain ``nominal``.
    nominal : float
        The unperturbed level (1 for ``scale``, the paper's value otherwise).
    unit : str
        Unit of the level, for tables and plots.
    fields : tuple of str
        ``PendubotParams`` fields, for the kinds ``scale`` and ``value`` (empty otherwise).
    """

    name: str
    kind: str
    levels: tuple[float, ...]
    nominal: float
    unit: str = "-"
    fields: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if (
            not isinstance(self.name, str)
            or not self.name.replace("_", "").replace("-", "").isalnum()
        ):
            raise ValueError(f"axis name must be alphanumeric (with _ or -), got {self.name!r}")
        if self.kind not in AXIS_KINDS:
            raise ValueError(
                f"axis {self.name}: kind must be one of {list(AXIS_KINDS)}, got {self.kind!r}"
            )
        levels = tuple(check_real(v, f"axis {self.name} level") for v in self.levels)
        if not levels or any(b <= a for a, b in itertools.pairwise(levels)):
            raise ValueError(f"axis {self.name}: levels must be non-empty and increasing")
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "nominal", check_real(self.nominal, f"axis {self.name} nominal"))
        object.__setattr__(self, "fields", tuple(self.fields))
        if self.kind in ("scale", "value"):
            bad = [f for f in self.fields if f not in _FIELDS]
            if not self.fields or bad:
                raise ValueError(
                    f"axis {self.name}: fields must be PendubotParams fields, got {self.fields}"
                )
        elif self.fields:
            raise ValueError(f"axis {self.name}: fields apply only to kinds scale and value")
        if self.kind in ("scale", "alpha", "alpha_known", "amplitude") and levels[0] <= 0.0:
            raise ValueError(f"axis {self.name}: levels of kind {self.kind} must be > 0")
        if self.kind == "amplitude" and levels[-1] >= math.pi / 2:
            raise ValueError(f"axis {self.name}: amplitudes must be < pi/2 rad")
        nonneg = ("obs_noise", "torque_noise", "lag", "delay", "pulses", "value")
        if self.kind in nonneg and levels[0] < 0.0:
            raise ValueError(f"axis {self.name}: levels of kind {self.kind} must be >= 0")

    def label(self) -> str:
        """``name [unit]`` for axis labels."""
        return f"{self.name} [{self.unit}]"


@dataclass(frozen=True)
class SweepConfig:
    """The whole sweep: axes, episodes and the tracking criterion (JSON-serialisable).

    Parameters
    ----------
    axes : tuple of Axis
    duration : float
        Episode length, s (default 30, the paper's horizon).
    dt : float
        Control period, s (default 0.01, the env's default).
    window_start : float
        Start of the steady-state window, s (default 10, as
        :class:`~agents.evaluation.metrics.MetricsConfig`).
    success_rms : float
        Steady-state RMS threshold, rad (default 0.05, as
        :class:`~agents.evaluation.metrics.MetricsConfig`).
    random_starts : int
        Episodes per level besides the paper's initial condition, drawn from the env's start
        distribution with seeds ``seed, seed + 1, ...`` (default 3).
    seed : int
        Seed of the random starts and of the noise and pulse generators.
    velocity_noise_ratio : float
        Ratio of the velocity to the angle noise std on the ``obs_noise`` axis (default 10:
        velocities come from differentiated encoders). The reference ``w`` is noiseless.
    pulse_rate, pulse_duration : float
        Rate (1/s) and length (s) of the pulses of the ``pulses`` axis (defaults 0.5/s,
        0.1 s).
    version : int
        :data:`SWEEP_VERSION`.
    """

    axes: tuple[Axis, ...]
    duration: float = 30.0
    dt: float = 0.01
    window_start: float = 10.0
    success_rms: float = 0.05
    random_starts: int = 3
    seed: int = 0
    velocity_noise_ratio: float = 10.0
    pulse_rate: float = 0.5
    pulse_duration: float = 0.1
    version: int = SWEEP_VERSION

    def __post_init__(self) -> None:
        if not isinstance(self.axes, tuple) or not all(isinstance(a, Axis) for a in self.axes):
            raise TypeError("axes must be a tuple of Axis")
        names = [a.name for a in self.axes]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"axes must be non-empty with distinct names, got {names}")
        check_positive(self.duration, "duration")
        check_positive(self.dt, "dt")
        check_positive(self.window_start, "window_start", strict=False)
        if self.window_start >= self.duration:
            raise ValueError("window_start must be < duration")
        check_positive(self.success_rms, "success_rms")
        check_int(self.random_starts, "random_starts", minimum=0)
        check_int(self.seed, "seed", minimum=0)
        check_positive(self.velocity_noise_ratio, "velocity_noise_ratio", strict=False)
        check_positive(self.pulse_rate, "pulse_rate", strict=False)
        check_positive(self.pulse_duration, "pulse_duration")
        if self.version != SWEEP_VERSION:
            raise ValueError(
                f"sweep version {self.version!r} is not supported (this package: {SWEEP_VERSION})"
            )
        for a in self.axes:
            if a.kind == "delay":
                steps = [v / self.dt for v in a.levels]
                if any(abs(s - round(s)) > 1e-9 for s in steps):
                    raise ValueError(
                        f"axis {a.name}: delays must be whole multiples of dt = {self.dt} s"
                    )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``sweep.json``."""
        d = asdict(self)
        d["axes"] = [asdict(a) for a in self.axes]
        return d

    @classmethod
    def from_dict(cls, data: object) -> SweepConfig:
        """Inverse of :meth:`to_dict`, with errors that say what is wrong.

        Raises
        ------
        TypeError
            Not a dict, or an axis that is not a dict.
        ValueError
            Missing ``version`` or ``axes``, another version, unknown or missing keys.
        """
        allowed = tuple(cls.__dataclass_fields__)
        d = check_mapping(data, "sweep", allowed)
        if "version" not in d:
            raise ValueError("sweep: no 'version' key; is this a pendubot robustness sweep file?")
        if d["version"] != SWEEP_VERSION:
            raise ValueError(
                f"sweep version {d['version']!r} is not supported (this package reads version "
                f"{SWEEP_VERSION}); re-create the sweep file"
            )
        if "axes" not in d or not isinstance(d["axes"], list):
            raise ValueError("sweep: 'axes' must be a list of axis definitions")
        axes = []
        for i, a in enumerate(d["axes"]):
            ad = check_mapping(a, f"sweep axes[{i}]", tuple(Axis.__dataclass_fields__))
            missing = [k for k in ("name", "kind", "levels", "nominal") if k not in ad]
            if missing:
                raise ValueError(f"sweep axes[{i}]: missing key(s) {missing}")
            if not isinstance(ad["levels"], list | tuple):
                raise TypeError(f"sweep axes[{i}]: levels must be a list of numbers")
            ad["levels"] = tuple(ad["levels"])
            ad["fields"] = tuple(ad.get("fields", ()))
            axes.append(Axis(**ad))
        d["axes"] = tuple(axes)
        return cls(**d)


def _scale(name: str, fields: tuple[str, ...], levels: tuple[float, ...]) -> Axis:
    return Axis(name, "scale", levels, 1.0, "x nominal", fields)


_SCALES = (0.5, 0.7, 0.85, 1.0, 1.15, 1.3, 1.5)


_FRICTION = (0.0, 0.002, 0.005, 0.01, 0.02, 0.05)


#: The default sweep (:data:`SWEEP_VERSION` 1).
DEFAULT_SWEEP = SweepConfig(
    axes=(
        _scale("m1", ("m1",), _SCALES),
        _scale("m2", ("m2",), _SCALES),
        _scale("I1", ("I1",), _SCALES),
        _scale("I2", ("I2",), _SCALES),
        _scale("lc2", ("lc2",), _SCALES),
        _scale("masses_inertias", ("m1", "m2", "I1", "I2"), _SCALES),
        _scale("tau_max", ("tau_max",), (0.5, 0.75, 1.0, 1.25, 1.5)),
        # friction, joint by joint: at the shoulder it is matched (it enters where tau does),
        # at the passive elbow unmatched
        Axis("mu1", "value", _FRICTION, 0.0, "N m s/rad", ("mu1",)),
        Axis("mu2", "value", _FRICTION, 0.0, "N m s/rad", ("mu2",)),
        Axis("coulomb1", "value", _FRICTION, 0.0, "N m", ("coulomb1",)),
        Axis("coulomb2", "value", _FRICTION, 0.0, "N m", ("coulomb2",)),
        Axis("alpha", "alpha", (0.1, 0.2, 0.3, 0.5, 0.7, 1.0), 0.3, "rad/s"),
        Axis("alpha_known", "alpha_known", (0.1, 0.2, 0.3, 0.5, 0.7, 1.0), 0.3, "rad/s"),
        Axis("amplitude", "amplitude", (0.25, 0.5, 0.75, 1.0, 1.25, 1.4), 1.0, "rad"),
        Axis("phase", "phase", tuple(k * math.pi / 4 for k in range(8)), 0.0, "rad"),
        Axis("obs_noise", "obs_noise", (0.0, 0.001, 0.002, 0.005, 0.01, 0.02), 0.0, "rad"),
        Axis("torque_noise", "torque_noise", (0.0, 0.1, 0.2, 0.5, 1.0, 2.0), 0.0, "N m"),
        Axis("lag", "lag", (0.0, 0.005, 0.01, 0.02, 0.05, 0.1), 0.0, "s"),
        Axis("delay", "delay", (0.0, 0.01, 0.02, 0.03, 0.04), 0.0, "s"),
        Axis("pulses", "pulses", (0.0, 0.5, 1.0, 2.0, 4.0), 0.0, "N m"),
    )
)


#: A small sweep for tests and ``--quick``: 12 s episodes, the paper's start only.
QUICK_SWEEP = SweepConfig(
    axes=(
        _scale("m2", ("m2",), (0.7, 1.0, 1.3)),
        Axis("mu2", "value", (0.0, 0.05), 0.0, "N m s/rad", ("mu2",)),
        Axis("alpha", "alpha", (0.3, 0.6), 0.3, "rad/s"),
        Axis("alpha_known", "alpha_known", (0.3, 0.6), 0.3, "rad/s"),
        Axis("amplitude", "amplitude", (0.5, 1.0), 1.0, "rad"),
        Axis("obs_noise", "obs_noise", (0.0, 0.005), 0.0, "rad"),
        Axis("torque_noise", "torque_noise", (0.0, 0.5), 0.0, "N m"),
        Axis("lag", "lag", (0.0, 0.02), 0.0, "s"),
        Axis("delay", "delay", (0.0, 0.02), 0.0, "s"),
        Axis("pulses", "pulses", (0.0, 1.0), 0.0, "N m"),
    ),
    duration=12.0,
    window_start=6.0,
    random_starts=0,
)


def load_sweep(path: str | Path) -> SweepConfig:
    """Read a sweep written as ``sweep.json`` (its ``"sweep"`` entry) or a bare definition.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a truncated or
    non-JSON file, another version or a malformed definition, naming the file.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"sweep file {p} does not exist")
    try:
        data = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"sweep file {p} is not valid JSON (truncated?): {err}") from None
    except OSError as err:
        raise ValueError(f"sweep file {p} cannot be read: {err.strerror or err}") from None
    if isinstance(data, dict) and "sweep" in data:
        data = data["sweep"]
    try:
        return SweepConfig.from_dict(data)
    except (TypeError, ValueError) as err:
        raise type(err)(f"sweep file {p}: {err}") from None


# ================================================================ simulation
PAPER_START = ((1.3, 0.2, 0.0, 0.0), (0.0, 1.0))


def _starts(cfg: SweepConfig) -> tuple[FloatArray, FloatArray]:
    """The paper's start and ``random_starts`` draws of the env's start distribution."""
    x, w = [PAPER_START[0]], [PAPER_START[1]]
    env = PendubotTrackEnv(dt=cfg.dt)
    for i in range(cfg.random_starts):
        _, info = env.reset(seed=cfg.seed + i)
        x.append(tuple(info["state"]))
        w.append(tuple(info["exo_state"]))
    return np.array(x, dtype=np.float64), np.array(w, dtype=np.float64)


@dataclass
class _Group:
    """Rows sharing one plant (a PendubotBatch) and one kind of signal perturbation."""

    axis: Axis
    levels: FloatArray  # (n,), the level of each row
    batch: PendubotBatch
    policy_key: float | None  # alpha the policy is designed for (None: nominal policy)
    tau_max: float
    obs_noise: ObservationNoiseProcess | None = None
    delay: InputDelayProcess | None = None
    lag: ActuatorLagProcess | None = None
    torque_noise: TorqueNoiseProcess | None = None
    pulses: TorquePulseProcess | None = None
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    rows: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n(self) -> int:
        return self.batch.num_envs


def _build_groups(cfg: SweepConfig, nominal: PendubotParams) -> list[_Group]:
    x0, w0 = _starts(cfg)
    n_ic = x0.shape[0]
    groups: list[_Group] = []
    for ai, axis in enumerate(cfg.axes):
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, ai]))
        common: dict[str, Any] = {"dt": cfg.dt, "duration": cfg.duration, "substeps": 4}
        if axis.kind in _PLANT_KINDS:
            for level in axis.levels:
                params, exo, key = nominal, ExosystemParams(), None
                if axis.kind == "scale":
                    params = nominal.scaled(**{f: level for f in axis.fields})
                elif axis.kind == "value":
                    params = nominal.replace(**{f: level for f in axis.fields})
                else:
                    exo = ExosystemParams(alpha=level)
                    if axis.kind == "alpha_known" and level != ExosystemParams().alpha:
                        key = level  # the policy is designed for this alpha
                b = start_batch(x0, w0, params=params, exo=exo, **common)
                groups.append(_Group(axis, np.full(n_ic, level), b, key, params.tau_max, rng=rng))
            continue
        levels = np.repeat(np.array(axis.levels), n_ic)
        n = levels.size
        xs, ws = np.tile(x0, (len(axis.levels), 1)), np.tile(w0, (len(axis.levels), 1))
        if axis.kind == "amplitude":
            ws = ws / np.linalg.norm(ws, axis=1, keepdims=True) * levels[:, None]
        elif axis.kind == "phase":
            ws = np.stack([np.sin(levels), np.cos(levels)], axis=1)
        b = start_batch(xs, ws, params=nominal, **common)
        g = _Group(axis, levels, b, None, nominal.tau_max, rng=rng)
        r = cfg.velocity_noise_ratio
        if axis.kind == "obs_noise":
            g.obs_noise = ObservationNoiseProcess(levels[:, None] * np.array([1, 1, r, r, 0, 0]))
        elif axis.kind == "torque_noise":
            g.torque_noise = TorqueNoiseProcess(levels)
        elif axis.kind == "lag":
            g.lag = ActuatorLagProcess(levels, cfg.dt)
            g.lag.reset(n)
        elif axis.kind == "delay":
            g.delay = InputDelayProcess(np.rint(levels / cfg.dt).astype(np.int64))
            g.delay.reset(n)
        elif axis.kind == "pulses":
            g.pulses = TorquePulseProcess(
                cfg.pulse_rate, (levels, levels), cfg.pulse_duration, cfg.dt
            )
            g.pulses.reset(n)
        groups.append(g)
    start = 0
    for g in groups:
        g.rows = np.arange(start, start + g.n)
        start += g.n
    return groups


def _segment(g: _Group) -> Segment:
    """The group's rows with its signal-path perturbations, for the closed-loop driver."""
    observe = actuate = None
    if g.obs_noise is not None:
        noise = g.obs_noise

        def observe(o: NDArray[np.float32]) -> NDArray[np.float32]:
            return np.clip(noise.apply(o, g.rng), OBS_LOW, OBS_HIGH).astype(np.float32)

    if any(p is not None for p in (g.delay, g.lag, g.torque_noise, g.pulses)):

        def actuate(a: FloatArray) -> FloatArray:
            if g.delay is not None:
                a = g.delay.apply(a)
            if g.lag is not None:
                a = g.lag.apply(a)
            if g.torque_noise is not None:
                a = a + g.torque_noise.sample(g.n, g.rng) / g.tau_max
            if g.pulses is not None:
                a = a + g.pulses.sample(g.n, g.rng) / g.tau_max
            return a

    return Segment(g.batch, observe, actuate)


@dataclass(frozen=True)
class SweepResult:
    """Everything the sweep measured.

    Attributes
    ----------
    config : SweepConfig
    policies : tuple of str
        Policy names, in order.
    rows : list of dict
        One per (policy, axis, level): ``policy``, ``axis``, ``level``, ``episodes``,
        ``terminated``, ``rms_worst``, ``rms_median``, ``max_error_worst`` (rad; ``inf`` if
        an episode terminated / all terminated) and ``tracks`` (bool).
    seconds : dict of str to float
        Wall-clock time of each policy's run, s, and ``"total"``.
    cpu_seconds : dict of str to float
        The same in CPU time of this process (on a shared machine the wall clock also
        counts the other processes' time slices).
    """

    config: SweepConfig
    policies: tuple[str, ...]
    rows: list[dict[str, Any]]
    seconds: dict[str, float]
    cpu_seconds: dict[str, float] = field(default_factory=dict)

    def scores(self) -> dict[tuple[str, str], float]:
        """``(policy, axis) -> fraction of the axis's levels that track``."""
        out: dict[tuple[str, str], list[bool]] = {}
        for r in self.rows:
            out.setdefault((r["policy"], r["axis"]), []).append(bool(r["tracks"]))
        return {k: float(np.mean(v)) for k, v in out.items()}

    def level_rows(self, policy: str, axis: str) -> list[dict[str, Any]]:
        """The rows of one policy and axis, in level order."""
        return [r for r in self.rows if r["policy"] == policy and r["axis"] == axis]


def run_sweep(
    policies: Sequence[str],
    config: SweepConfig = DEFAULT_SWEEP,
    *,
    progress: bool = False,
) -> SweepResult:
    """Run the sweep for every policy name (see :func:`agents.policies.registry.make_policy`).

    Parameters
    ----------
    policies : sequence of str
        Policy names; each is built with the nominal model (paper's parameters,
        ``alpha = 0.3``, the sweep's ``dt``, ``tau_max = 4``).
    config : SweepConfig
    progress : bool
        Show a tqdm progress bar over the simulated control periods.
    """
    from agents.policies.registry import check_distinct

    if isinstance(policies, str) or not policies:
        raise ValueError("policies must be a non-empty sequence of policy names")
    policies = check_distinct(policies)
    if not isinstance(config, SweepConfig):
        raise TypeError(f"config must be a SweepConfig, got {type(config).__name__}")
    nominal = PendubotParams()
    exo0 = ExosystemParams()
    steps = max(1, round(config.duration / config.dt))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps * len(policies), unit="step", desc="robustness")
    rows: list[dict[str, Any]] = []
    seconds: dict[str, float] = {}
    cpu: dict[str, float] = {}
    t_all, c_all = time.perf_counter(), time.process_time()
    for name in policies:
        t0, c0 = time.perf_counter(), time.process_time()
        rows += _sweep_policy(name, config, nominal, exo0.alpha, bar)
        seconds[name] = time.perf_counter() - t0
        cpu[name] = time.process_time() - c0
    seconds["total"] = time.perf_counter() - t_all
    cpu["total"] = time.process_time() - c_all
    if bar is not None:
        bar.close()
    return SweepResult(config, tuple(policies), rows, seconds, cpu)


def _sweep_policy(
    name: str, config: SweepConfig, nominal: PendubotParams, alpha: float, bar: Any
) -> list[dict[str, Any]]:
    """One policy's rows of :class:`SweepResult`: every group of the sweep in one closed
    loop, scored per axis and level."""
    groups = _build_groups(config, nominal)
    policy = _group_policy(name, groups, config, nominal, alpha)
    if bar is not None:
        bar.set_postfix_str(name)
    steps = max(1, round(config.duration / config.dt))
    out = run_closed_loop(
        policy,
        [_segment(g) for g in groups],
        steps,
        record=False,
        window_from=round(config.window_start / config.dt),
        progress=bar,
    )
    return _level_rows(name, config, groups, out)


def _group_policy(
    name: str,
    groups: Sequence[_Group],
    config: SweepConfig,
    nominal: PendubotParams,
    alpha: float,
) -> Policy:
    """The policy ``name`` on every group's rows: designed for the nominal model at
    ``alpha``, or for a group's design alpha (``policy_key``) where it has one.

    A loaded agent is told a group's design alpha as the suite tells it each condition's
    (its ``with_task``): a residual agent's expert is designed for it, and a model that
    observes the frequency, or a feature designed for it, is told it. A plain MLP agent
    sees only ``w``, and its ``with_task`` returns the agent itself, so it is asked once for
    every group."""
    from agents.policies.registry import POLICY_NAMES, make_policy

    n = sum(g.n for g in groups)
    tau_max = nominal.tau_max
    base = make_policy(name, params=nominal, alpha=alpha, dt=config.dt, tau_max=tau_max)
    designs: dict[float | None, Policy] = {None: base}
    for g in groups:
        key = g.policy_key
        if key is None or key in designs:
            continue
        if name in POLICY_NAMES:
            designs[key] = make_policy(name, params=nominal, alpha=key, dt=config.dt)
        else:
            told = getattr(base, "with_task", None)
            designs[key] = base if told is None else told(alpha=key, dt=config.dt, tau_max=tau_max)
    # one predict per distinct policy: an agent that is not told alpha serves every design
    return policy_on_rows([(designs[g.policy_key], g.rows) for g in groups], n)


def _level_rows(
    name: str, config: SweepConfig, groups: Sequence[_Group], out: ClosedLoopResult
) -> list[dict[str, Any]]:
    """The closed loop's rows scored per axis and level (one row of the result each)."""
    rows: list[dict[str, Any]] = []
    rms_all = np.where(out.terminated, np.inf, out.window_rms)
    max_all = np.where(out.terminated, np.inf, out.window_max)
    for axis in config.axes:
        axis_groups = [g for g in groups if g.axis is axis]
        idx = np.concatenate([g.rows for g in axis_groups])
        lv = np.concatenate([g.levels for g in axis_groups])
        for level in axis.levels:
            sel = idx[lv == level]
            rms, mxe, term = rms_all[sel], max_all[sel], out.terminated[sel]
            finite = rms[np.isfinite(rms)]
            rows.append(
                {
                    "policy": name,
                    "axis": axis.name,
                    "level": level,
                    "episodes": int(sel.size),
                    "terminated": int(term.sum()),
                    "rms_worst": float(rms.max()),
                    "rms_median": float(np.median(finite)) if finite.size else math.inf,
                    "max_error_worst": float(mxe.max()),
                    "tracks": bool(not term.any() and rms.max() < config.success_rms),
                    "termination_reasons": ";".join(
                        sorted(set(out.termination_reason[sel]) - {""})
                    ),
                }
            )
    return rows


# ================================================================== outputs
def _fmt(v: float) -> str:
    if math.isinf(v):
        return "term."
    return f"{v:.3g}"


def _level(axis: Axis, v: float) -> str:
    if axis.kind in ("delay", "lag"):
        return f"{1000 * v:g} ms"
    if axis.kind == "phase":
        return f"{v / math.pi:.3g} pi"
    return f"{v:g}"


def _markdown(res: SweepResult) -> str:
    from agents.policies.registry import policy_labels

    cfg = res.config
    scores = res.scores()
    labels = policy_labels(res.policies)
    label_of = dict(zip(res.policies, labels, strict=True))
    lines = [
        "# Robustness sweep",
        "",
        f"Sweep version {cfg.version}; {cfg.duration:g} s episodes at dt = {cfg.dt:g} s from "
        f"{1 + cfg.random_starts} initial condition(s) per level (the paper's and "
        f"{cfg.random_starts} random starts, seed {cfg.seed}). A level *tracks* when no episode "
        f"terminates and every steady-state RMS error (t >= {cfg.window_start:g} s) is below "
        f"{cfg.success_rms:g} rad; the score is the fraction of levels that track. Policies "
        f"keep the nominal model (paper's parameters, alpha = 0.3 rad/s) except on "
        f"``alpha_known``. Run time {res.seconds['total']:.1f} s wall clock, "
        f"{res.cpu_seconds.get('total', math.nan):.1f} s CPU.",
        "",
        "## Scores (fraction of levels tracked)",
        "",
        "| axis | levels | " + " | ".join(labels) + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    for axis in cfg.axes:
        lv = ", ".join(_level(axis, v) for v in axis.levels)
        cells = [f"{scores[(p, axis.name)]:.2f}" for p in res.policies]
        lines.append(f"| {axis.name} | {lv} | " + " | ".join(cells) + " |")
    mean = [np.mean([scores[(p, a.name)] for a in cfg.axes]) for p in res.policies]
    lines.append("| **mean** | | " + " | ".join(f"**{m:.2f}**" for m in mean) + " |")
    lines += ["", "## Worst steady-state RMS error (rad) per level", ""]
    for axis in cfg.axes:
        lines += [
            f"### {axis.name} ({AXIS_KINDS[axis.kind]}"
            + (f"; fields {', '.join(axis.fields)}" if axis.fields else "")
            + f"; nominal {_level(axis, axis.nominal)})",
            "",
            "| level | " + " | ".join(labels) + " |",
            "|---|" + "---|" * len(labels),
        ]
        per = {p: res.level_rows(p, axis.name) for p in res.policies}
        for i, level in enumerate(axis.levels):
            cells = []
            for p in res.policies:
                r = per[p][i]
                mark = "" if r["tracks"] else " ✗"
                cells.append(_fmt(r["rms_worst"]) + mark)
            lines.append(f"| {_level(axis, level)} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "Run time per policy, s wall (CPU): "
        + ", ".join(
            f"{label_of[p]} {res.seconds[p]:.1f} ({res.cpu_seconds.get(p, math.nan):.1f})"
            for p in res.policies
        ),
        "",
    ]
    return "\n".join(lines)


def _plot(res: SweepResult, axis: Axis, path: Path) -> None:
    # the object-oriented API draws off-screen without switching the process's backend,
    # so notebooks keep plotting inline
    from matplotlib.figure import Figure

    from agents.policies.registry import policy_labels

    labels = policy_labels(res.policies)
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    levels = np.array(axis.levels)
    xs = levels * 1000 if axis.kind in ("delay", "lag") else levels
    finite_all = [
        r["rms_worst"] for r in res.rows if r["axis"] == axis.name and math.isfinite(r["rms_worst"])
    ]
    top = max([res.config.success_rms * 10, *finite_all]) * 2.0
    bottom = max(min([res.config.success_rms / 100, *finite_all]) / 2.0, 1e-6)
    # terminations are crosses above the curves, one row per policy so that none hides another
    lift = 1.25
    for i, p in enumerate(res.policies):
        rms = np.array([r["rms_worst"] for r in res.level_rows(p, axis.name)])
        (line,) = ax.plot(xs, np.where(np.isfinite(rms), rms, np.nan), "o-", label=labels[i])
        term = ~np.isfinite(rms)
        if term.any():
            y = top * lift**i
            ax.plot(xs[term], np.full(term.sum(), y), "x", color=line.get_color(), ms=8)
    ax.plot([], [], "x", color="k", ms=9, label="terminated")
    ax.axhline(res.config.success_rms, color="k", ls="--", lw=1, label="threshold")
    nominal = axis.nominal * (1000 if axis.kind in ("delay", "lag") else 1)
    ax.axvline(nominal, color="0.6", ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_ylim(bottom, top * lift ** len(res.policies))
    unit = "ms" if axis.kind in ("delay", "lag") else axis.unit
    ax.set_xlabel(f"{axis.name} [{unit}]")
    ax.set_ylabel("worst steady-state RMS error [rad]")
    ax.set_title(f"{axis.name}: {AXIS_KINDS[axis.kind]}", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)


def write_outputs(
    res: SweepResult, out: Path | OutputDir, *, overwrite: bool = False
) -> list[Path]:
    """Write the markdown, CSV, JSON and PNG outputs into ``out``; return their paths.

    ``out`` is a directory (checked and entered here as an :class:`agents.outputs.OutputDir`:
    empty unless ``overwrite``) or an entered ``OutputDir``. Every file is written
    atomically.
    """
    if not isinstance(out, OutputDir):
        with OutputDir(out, command="robustness", overwrite=overwrite) as target:
            return write_outputs(res, target)
    from agents.policies.registry import policy_labels

    paths = [out.write_text("robustness.md", _markdown(res))]
    cols = list(res.rows[0])
    paths.append(out.write_csv("robustness.csv", res.rows, cols))
    scores = res.scores()
    labels = dict(zip(res.policies, policy_labels(res.policies), strict=True))
    score_rows = [
        {
            "policy": p,
            "axis": a.name,
            "score": f"{scores[(p, a.name)]:.4f}",
            "levels_tracked": round(scores[(p, a.name)] * len(a.levels)),
            "levels": len(a.levels),
        }
        for p in res.policies
        for a in res.config.axes
    ]
    score_cols = ["policy", "axis", "score", "levels_tracked", "levels"]
    paths.append(out.write_csv("scores.csv", score_rows, score_cols))
    meta = {
        "sweep": res.config.to_dict(),
        "policies": list(res.policies),
        "labels": labels,
        "seconds": res.seconds,
        "cpu_seconds": res.cpu_seconds,
    }
    paths.append(out.write_json("sweep.json", meta))
    for axis in res.config.axes:
        png = out.register(f"{axis.name}.png")
        _plot(res, axis, png)
        paths.append(png)
    return paths
