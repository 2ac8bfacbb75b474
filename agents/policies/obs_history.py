"""Observation history: what an MLP policy sees of the past.

The expert has an integral state and the task's output has a phase; a memoryless MLP sees
neither. Two RL Zoo hyperparameter keys give a ``pendubot train`` policy a memory:

* ``frame_stack: K`` stacks the last ``K`` observations, as the Zoo's ``frame_stack`` does:
  SB3's ``VecFrameStack`` after ``VecNormalize``, so each frame is normalised and the stack
  of a new episode is zeros but for its reset observation.
* ``env_wrapper: agents.policies.integral_obs.ErrorIntegralObservation`` (optionally with its
  keyword arguments ``leak_time`` and ``clip``, in the Zoo's ``- NAME: {kwargs}`` form) appends the
  leaky, clipped error integral of :mod:`agents.policies.integral_obs`. The batched training env
  runs its vector form, :class:`agents.policies.integral_obs.VecErrorIntegral`, which gives the same
  values bit for bit; ``python -m rl_zoo3.train`` applies the Gymnasium wrapper itself.
* ``env_wrapper: agents.policies.frequency_obs.ReferenceFrequencyObservation`` appends the
  episode's reference frequency ``alpha`` (:mod:`agents.policies.frequency_obs`; vector form
  :class:`~agents.policies.frequency_obs.VecReferenceFrequency`). It is not a memory but what the
  regulators are told; it goes through the same pipeline. With the integral too, the list is
  ``[FREQUENCY, INTEGRAL]`` in that order (the Zoo applies a list's wrappers first to last), and
  a frame is ``(obs, alpha, integral)``.
* ``env_wrapper: agents.policies.sliding_obs.SlidingVariableObservation`` appends the feature
  ``|sigma|^(1/2) sign(sigma)`` of the expert's sliding variable
  (:mod:`agents.policies.sliding_obs`; vector form
  :class:`~agents.policies.sliding_obs.VecSlidingVariable`): a function of the observation, not
  a memory. In a list it goes after the frequency and before the integral, and a frame is
  ``(obs, [alpha], s, [integral])``. With its keyword argument ``episode_alpha: true`` (the
  Zoo's ``- NAME: {episode_alpha: true}`` form) the surface is the expert's for the episode's
  ``alpha`` rather than the design frequency's.
* ``env_wrapper: agents.policies.law_obs.SuperTwistingTermsObservation`` appends the
  super-twisting law's two terms, ``s`` and the expert's integral ``u1 / tau_max``, from the
  expert designed for the episode's ``alpha`` (:mod:`agents.policies.law_obs`; vector form
  :class:`~agents.policies.law_obs.VecSuperTwistingTerms`): an expert-guided input whose state
  is the law's integral. In a list it goes after the sliding feature and before the error
  integral; a frame is ``(obs, [alpha], [s], [s, u1 / tau_max], [integral])``.

``--bc``, ``--dagger`` and ``--prefill`` take any ``env_wrapper`` (the expert's data are
collected through the same wrappers), not a ``frame_stack``.

The training pipeline is ``env -> [VecReferenceFrequency] -> [VecSlidingVariable] ->
[VecSuperTwistingTerms] -> [VecErrorIntegral] -> VecMonitor ->
[VecNormalize] -> [VecFrameStack]`` (:meth:`ObservationHistory.wrap_inner`,
:meth:`~ObservationHistory.wrap_outer`). A model trained with any of these keys records an
:class:`ObservationHistory` in its ``pendubot.json``; :func:`agents.policies.sb3_models.load_agent`
then rebuilds the model's input from raw observations (:meth:`ObservationHistory.inputs`), with
the integrals and the stack carried in SB3's ``predict`` state: a caller passes back the state
that ``predict`` returns, with ``episode_start``, as for a recurrent policy (the package's
rollouts, batched rollouts and suite do). The frequency (which the law's terms are designed
for, too) is the agent's, not a state: the training env's ``alpha`` when loaded, the
condition's once
:func:`agents.policies.registry.make_policy` has told it (``SB3Agent.with_task``).
``tests/test_obs_history.py`` checks that the inputs equal the training
pipeline's observations bit for bit, across autoresets.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecFrameStack
from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

from agents.policies.frequency_obs import (
    VecReferenceFrequency,
    append_frequency,
    check_frequencies,
    frequency_space,
)
from agents.policies.integral_obs import (
    VecErrorIntegral,
    check_leak_time,
    integral_parameters,
    integral_space,
    integral_step,
)
from agents.policies.law_obs import VecSuperTwistingTerms, law_space, law_terms
from agents.policies.residual import ExpertBank
from agents.policies.sliding_obs import VecSlidingVariable, append_sliding, sliding_space

__all__ = [
    "FREQUENCY_WRAPPER",
    "INTEGRAL_WRAPPER",
    "LAW_WRAPPER",
    "SLIDING_WRAPPER",
    "HistoryState",
    "ObservationHistory",
]

#: The ``env_wrapper`` of the error integral (the Zoo's dotted name of the Gymnasium class).
INTEGRAL_WRAPPER = "agents.policies.integral_obs.ErrorIntegralObservation"
#: The ``env_wrapper`` of the reference frequency.
FREQUENCY_WRAPPER = "agents.policies.frequency_obs.ReferenceFrequencyObservation"
#: The ``env_wrapper`` of the sliding-variable feature.
SLIDING_WRAPPER = "agents.policies.sliding_obs.SlidingVariableObservation"
#: The ``env_wrapper`` of the super-twisting law's two terms.
LAW_WRAPPER = "agents.policies.law_obs.SuperTwistingTermsObservation"
#: The order of a frame's appended columns, and of a Zoo list of wrappers.
_WRAPPER_ORDER = (FREQUENCY_WRAPPER, SLIDING_WRAPPER, LAW_WRAPPER, INTEGRAL_WRAPPER)
#: The wrappers' keyword arguments, and the fields of :class:`ObservationHistory` they set.
_WRAPPER_KWARGS = {
    INTEGRAL_WRAPPER: {"leak_time": "leak_time", "clip": "clip"},
    SLIDING_WRAPPER: {"episode_alpha": "sliding_episode_alpha"},
}


@dataclass
class HistoryState:
    """What :meth:`ObservationHistory.inputs` carries between calls, per row.

    Attributes
    ----------
    integral : ndarray, float64, shape (N,)
        The error integral (zeros without one).
    stack : ndarray, float32, shape (N, K * D)
        The stacked normalised frames, oldest first (``K`` = 1: the last frame).
    law_u1 : ndarray, float64, shape (N,)
        The super-twisting integral of the next observation, N m (zeros without the law's
        terms).
    """

    integral: NDArray[np.float64]
    stack: NDArray[np.float32]
    law_u1: NDArray[np.float64]


@dataclass(frozen=True)
class ObservationHistory:
    """The observation-history set-up of a model: a frame stack, the error integral, the
    reference frequency, the sliding-variable feature and/or the law's two terms.

    Parameters
    ----------
    frame_stack : int
        Frames stacked (>= 1; 1: none).
    integral : bool
        Whether the error integral is appended (before stacking).
    leak_time : float or None
        The integral's leak time constant, s (None: no leak); see
        :mod:`agents.policies.integral_obs`.
    clip : float
        The integral's bound, rad s.
    dt : float
        The control period the integral runs at, s.
    frequency : bool
        Whether the reference frequency ``alpha`` is appended, before the integral
        (:mod:`agents.policies.frequency_obs`).
    sliding : bool
        Whether the feature ``|sigma|^(1/2) sign(sigma)`` is appended, after the frequency and
        before the integral (:mod:`agents.policies.sliding_obs`).
    sliding_episode_alpha : bool
        Whether the sliding feature's surface is the expert's for the episode's reference
        frequency (the wrapper's ``episode_alpha``) rather than the design frequency 0.3's;
        only with ``sliding``.
    law : bool
        Whether the super-twisting law's terms ``s`` and ``u1 / tau_max`` are appended, after
        the sliding feature and before the integral (:mod:`agents.policies.law_obs`).
    tau_max : float
        The torque limit (N m) of the expert behind the law's terms: the env's.
    """

    frame_stack: int = 1
    integral: bool = False
    leak_time: float | None = 5.0
    clip: float = 1.0
    dt: float = 0.01
    frequency: bool = False
    sliding: bool = False
    law: bool = False
    tau_max: float = 4.0
    sliding_episode_alpha: bool = False

    def __post_init__(self) -> None:
        k = self.frame_stack
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise ValueError(f"frame_stack must be an integer >= 1, got {k!r}")
        object.__setattr__(self, "frame_stack", int(k))
        for name in ("integral", "frequency", "sliding", "law", "sliding_episode_alpha"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if self.sliding_episode_alpha and not self.sliding:
            raise ValueError("sliding_episode_alpha is an option of the sliding feature: sliding")
        dt, _, clip = integral_parameters(self.dt, self.leak_time, self.clip)
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "clip", clip)
        object.__setattr__(self, "leak_time", check_leak_time(self.leak_time))
        tau_max = self.tau_max
        if (
            isinstance(tau_max, bool)
            or not isinstance(tau_max, int | float | np.floating)
            or not (np.isfinite(tau_max) and tau_max > 0)
        ):
            raise ValueError(f"tau_max must be a finite number > 0, got {tau_max!r}")
        object.__setattr__(self, "tau_max", float(tau_max))

    @cached_property
    def bank(self) -> ExpertBank:
        """The experts behind the law's terms and an episode-alpha sliding feature, one per
        reference frequency met (built once)."""
        return ExpertBank(self.dt, self.tau_max)

    @property
    def needs_alpha(self) -> bool:
        """Whether :meth:`inputs` needs the rows' reference frequencies: the frequency is
        appended, or the law's terms or the sliding feature are designed for it."""
        return self.frequency or self.law or self.sliding_episode_alpha

    @cached_property
    def decay(self) -> float:
        """The integral's per-step factor ``exp(-dt / leak_time)``, 1 without a leak (computed
        once: ``inputs`` runs at every step)."""
        return integral_parameters(self.dt, self.leak_time, self.clip)[1]

    # ------------------------------------------------------------------ hyperparameters
    @classmethod
    def from_hyperparams(
        cls, hp: Mapping[str, Any], dt: float, tau_max: float = 4.0
    ) -> ObservationHistory | None:
        """The set-up that the ``frame_stack`` and ``env_wrapper`` keys of a Zoo entry ask
        for (``dt``, ``tau_max``: the env's), or None if neither does. Raises ``ValueError``
        for any other ``env_wrapper``."""
        stack = hp.get("frame_stack")
        wrapper = hp.get("env_wrapper")
        if stack is None and wrapper is None:
            return None
        names: tuple[str, ...] = ()
        kwargs: dict[str, Any] = {}
        if wrapper is not None:
            names, kwargs = _wrappers(wrapper)
        return cls(
            frame_stack=1 if stack is None else stack,
            integral=INTEGRAL_WRAPPER in names,
            frequency=FREQUENCY_WRAPPER in names,
            sliding=SLIDING_WRAPPER in names,
            law=LAW_WRAPPER in names,
            dt=dt,
            tau_max=tau_max,
            **kwargs,
        )

    def to_json(self) -> dict[str, Any]:
        """The ``pendubot.json`` record (``frequency``, ``sliding``, ``sliding_episode_alpha``
        and ``law``, with its ``tau_max``, only when on: the records of the models written
        before they existed are unchanged)."""
        record = dataclasses.asdict(self)
        for name in ("frequency", "sliding", "sliding_episode_alpha", "law"):
            if not record[name]:
                del record[name]
        if not self.law:
            del record["tau_max"]
        return record

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ObservationHistory:
        """Inverse of :meth:`to_json` (unknown keys are errors)."""
        unknown = set(data) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"observation_history has unknown keys {sorted(unknown)}")
        return cls(**dict(data))

    def frame_dim(self, obs_dim: int) -> int:
        """One frame's size: the raw observation's, plus one for each of the frequency, the
        sliding feature and the integral, and two for the law's terms."""
        extra = int(self.frequency) + int(self.sliding) + 2 * int(self.law) + int(self.integral)
        return obs_dim + extra

    def frame_space(self, space: spaces.Box) -> spaces.Box:
        """One frame's space (what ``VecNormalize`` normalises) for the env's ``space``."""
        if self.frequency:
            space = frequency_space(space)
        if self.sliding:
            space = sliding_space(space)
        if self.law:
            space = law_space(space)
        return integral_space(space, self.clip) if self.integral else space

    def observation_space(self, space: spaces.Box) -> spaces.Box:
        """The model's observation space: the frame's, stacked as ``VecFrameStack`` does."""
        frame = self.frame_space(space)
        if self.frame_stack == 1:
            return frame
        stacked = StackedObservations(1, self.frame_stack, frame).stacked_observation_space
        assert isinstance(stacked, spaces.Box)
        return stacked

    # ------------------------------------------------------------------------- training
    def wrap_inner(self, venv: VecEnv) -> VecEnv:
        """The wrappers that go under the monitor and the normalisation: the frequency, the
        sliding feature, the law's terms, then the integral."""
        if self.frequency:
            venv = VecReferenceFrequency(venv)
        if self.sliding:
            venv = VecSlidingVariable(venv, episode_alpha=self.sliding_episode_alpha)
        if self.law:
            venv = VecSuperTwistingTerms(venv)
        if not self.integral:
            return venv
        return VecErrorIntegral(venv, leak_time=self.leak_time, clip=self.clip, dt=self.dt)

    def wrap_outer(self, venv: VecEnv) -> VecEnv:
        """The wrapper that goes over the normalisation: the frame stack."""
        return venv if self.frame_stack == 1 else VecFrameStack(venv, self.frame_stack)

    # ------------------------------------------------------------------------ inference
    def initial_state(self, n: int, obs_dim: int) -> HistoryState:
        """Zeros for ``n`` rows of raw observations of size ``obs_dim``."""
        return HistoryState(
            np.zeros(n),
            np.zeros((n, self.frame_stack * self.frame_dim(obs_dim)), np.float32),
            np.zeros(n),
        )

    def inputs(
        self,
        observation: NDArray[Any],
        state: HistoryState | None,
        episode_start: Any,
        normalize: Callable[[NDArray[Any]], NDArray[np.float32]] | None,
        alpha: Any = None,
    ) -> tuple[NDArray[np.float32], HistoryState]:
        """The model's input for raw observations, and the new state.

        Parameters
        ----------
        observation : ndarray, shape (N, D)
            Raw observations, as the env returns them.
        state : HistoryState or None
            What the previous call returned; None starts every row.
        episode_start : array_like of bool, shape (N,), or None
            Rows whose observation is an episode's first (their integral and stack restart);
            None: none (every row, if ``state`` is None).
        normalize : callable or None
            The saved ``VecNormalize`` observation transform of one frame (None: identity).
        alpha : float or array_like, shape (N,), optional
            The rows' reference frequencies, rad/s: needed when :attr:`needs_alpha`, ignored
            otherwise.

        Returns
        -------
        x : ndarray, float32, shape (N, K * D')
            What the training pipeline gives the model at the same step.
        state : HistoryState
        """
        obs = np.asarray(observation)
        n, d = obs.shape
        if state is None:
            state, start = self.initial_state(n, d), np.ones(n, dtype=bool)
        else:
            if state.integral.shape != (n,):
                raise ValueError(f"state holds {state.integral.shape[0]} rows, the observation {n}")
            start = (
                np.zeros(n, dtype=bool)
                if episode_start is None
                else np.asarray(episode_start, dtype=bool).reshape(n)
            )
        frame = np.asarray(obs, dtype=np.float32)
        if self.needs_alpha and alpha is None:
            raise ValueError(
                "this history appends the reference frequency or terms designed for it: pass alpha"
            )
        if self.frequency:
            frame = append_frequency(frame, check_frequencies(alpha, n))
        if self.sliding:
            frame = (
                append_sliding(frame, alpha, self.bank)
                if self.sliding_episode_alpha
                else append_sliding(frame)
            )
        law_u1 = state.law_u1
        if self.law:
            # u1 = 0 at an episode's first observation, then the expert's own update
            u1 = np.where(start, 0.0, law_u1)
            frame, law_u1 = law_terms(frame, u1, alpha, self.bank)
        integral = state.integral
        if self.integral:
            # I_0 = 0 at an episode's first observation, then I_k from the observation after
            # step k (agents.policies.integral_obs.integral_step, on the float32 observation)
            stepped = integral_step(integral, obs, decay=self.decay, dt=self.dt, clip=self.clip)
            integral = np.where(start, 0.0, stepped)
            frame = np.concatenate([frame, integral.astype(np.float32)[:, None]], axis=1)
        if normalize is not None:
            frame = np.asarray(normalize(frame), dtype=np.float32)
        width = frame.shape[1]
        # VecFrameStack: roll the oldest frame out, zero a new episode's stack, new frame last
        stack = np.roll(state.stack, -width, axis=1)
        stack[start] = 0.0
        stack[:, -width:] = frame
        return stack.copy(), HistoryState(integral, stack, law_u1)


def _wrappers(wrapper: Any) -> tuple[tuple[str, ...], dict[str, Any]]:
    """``(the wrappers' names, the fields their kwargs set)`` from a Zoo ``env_wrapper`` value:
    ``NAME``, ``{NAME: kwargs}``, or a list of them in the order of a frame's columns
    (frequency, sliding feature, the law's terms, integral)."""
    items = list(wrapper) if isinstance(wrapper, list | tuple) else [wrapper]
    names: list[str] = []
    kwargs: dict[str, Any] = {}
    for item in items:
        if isinstance(item, Mapping):
            if len(item) != 1:
                raise ValueError(f"env_wrapper must name one wrapper per item, got {item!r}")
            ((name, kw),) = item.items()
        else:
            name, kw = item, None
        if name not in _WRAPPER_ORDER:
            raise ValueError(
                f"env_wrapper must be {INTEGRAL_WRAPPER!r}, {FREQUENCY_WRAPPER!r}, "
                f"{SLIDING_WRAPPER!r} and/or {LAW_WRAPPER!r} (the batched training env runs "
                f"their vector forms), got {name!r}"
            )
        if name in names:
            raise ValueError(f"env_wrapper names {name} twice")
        names.append(name)
        kw = dict(kw or {})
        allowed = _WRAPPER_KWARGS.get(name, {})
        unknown = set(kw) - set(allowed)
        if unknown:
            raise ValueError(f"{name} takes {list(allowed)} here, got {sorted(unknown)}")
        kwargs.update({allowed[k]: v for k, v in kw.items()})
    if not names:
        raise ValueError("env_wrapper is an empty list")
    ordered = sorted(names, key=_WRAPPER_ORDER.index)
    if names != ordered:
        raise ValueError(
            f"env_wrapper must list {' before '.join(ordered)}: a frame is (obs, [alpha], "
            "[sliding feature], [law's terms], [integral]), the order in which the Zoo applies "
            "a list"
        )
    return tuple(names), kwargs
