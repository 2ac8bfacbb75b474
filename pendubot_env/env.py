"""``PendubotTrack-v0/v1/v2``: make the Pendubot's second link track a sinusoidal reference."""

from __future__ import annotations

import dataclasses
import inspect
import math
import operator
from collections.abc import Mapping
from typing import Any, SupportsFloat, TypeVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from pendubot_env._kernels.task import (
    OUT_CODE,
    OUT_INFO,
    OUT_REWARD,
    OUT_TRUNCATED,
    OUT_W1,
    OUT_W2,
)
from pendubot_env.batch import SINGLE_OUT, PendubotBatch
from pendubot_env.config import HALF_PI, VELOCITY_BOUND, TaskConfig, default_text, task_fields
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.reference import TERMINATION_REASONS
from pendubot_env.validation import (
    check_mapping,
    check_positive,
    check_reset_options,
    check_seed,
)

__all__ = ["OBS_HIGH", "OBS_LOW", "PendubotTrackEnv", "as_exo", "as_params", "task_spec"]

#: Finite bounds of the observation ``(q1, q2, dq1, dq2, w1, w2)``; observations are clipped
#: to them (the true state is in ``info["state"]``).
OBS_LOW = np.array(
    [HALF_PI - math.pi, -math.pi, -VELOCITY_BOUND, -VELOCITY_BOUND, -HALF_PI, -HALF_PI],
    dtype=np.float32,
)
OBS_HIGH = np.array(
    [HALF_PI + math.pi, math.pi, VELOCITY_BOUND, VELOCITY_BOUND, HALF_PI, HALF_PI],
    dtype=np.float32,
)
_OPTION_KEYS = frozenset({"state", "exo_state", "params", "exo"})
# where PendubotBatch.step_single's values hold the outputs the step returns and the info
_REWARD, _CODE, _TRUNCATED = (SINGLE_OUT + row for row in (OUT_REWARD, OUT_CODE, OUT_TRUNCATED))
_W1, _W2 = SINGLE_OUT + OUT_W1, SINGLE_OUT + OUT_W2 + 1
_info_floats = operator.itemgetter(*(SINGLE_OUT + row for row in OUT_INFO.values()))


def _info(v: tuple[float, ...]) -> dict[str, Any]:
    """The single env's ``info`` from the values of :meth:`PendubotBatch.step_single`: new
    float64 arrays and Python floats.

    A dict display, the cheapest way to build it (it is a good part of a step's cost); its
    keys are :data:`pendubot_env.batch.INFO_KEYS` and its floats the rows of ``OUT_INFO``, in
    that order (``tests/test_env.py`` checks both against ``PendubotBatch.info_row``).
    """
    f = _info_floats(v)
    return {
        "state": np.array(v[:4]),
        "exo_state": np.array(v[_W1:_W2]),
        "reference": f[0],
        "tracking_error": f[1],
        "torque": f[2],
        "time": f[3],
        "reward_tracking": f[4],
        "reward_torque": f[5],
        "reward_tracking_wide": f[6],
        "reward_posture": f[7],
        "termination_reason": TERMINATION_REASONS[int(v[_CODE])],
    }


def as_params(
    value: PendubotParams | Mapping[str, float] | None,
    base: PendubotParams | None = None,
    name: str = "params",
) -> PendubotParams:
    """A :class:`~pendubot_env.params.PendubotParams` from itself, a (partial) dict of its
    fields, or None.

    A dict changes the fields it names and keeps the others from ``base`` (the paper's
    Pendubot if None); ``None`` gives ``base``. Errors name ``name``.
    """
    return _as_params_like(value, PendubotParams() if base is None else base, name)


def as_exo(
    value: ExosystemParams | Mapping[str, float] | None,
    base: ExosystemParams | None = None,
    name: str = "exo",
) -> ExosystemParams:
    """An :class:`~pendubot_env.params.ExosystemParams` from itself, a (partial) dict, or None
    (as :func:`as_params`)."""
    return _as_params_like(value, ExosystemParams() if base is None else base, name)


_P = TypeVar("_P", PendubotParams, ExosystemParams)


def _as_params_like(value: Any, base: _P, name: str) -> _P:
    cls = type(base)
    if value is None:
        return base
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        changes = check_mapping(value, name, tuple(base.to_dict()))
        try:
            return cls.from_dict({**base.to_dict(), **changes})
        except (TypeError, ValueError) as err:
            raise type(err)(f"{name}: {err}") from None
    article = "an" if cls.__name__[0] in "AEIOU" else "a"
    raise TypeError(
        f"{name} must be {article} {cls.__name__} or a dict, got {type(value).__name__}"
    )


def task_spec(
    *,
    params: PendubotParams | Mapping[str, float] | None = None,
    exo: ExosystemParams | Mapping[str, float] | None = None,
    tau_max: float | None = None,
    **task: Any,
) -> tuple[TaskConfig, PendubotParams, ExosystemParams]:
    """The env's keyword arguments as ``(TaskConfig, plant, exosystem)``, validated.

    ``task`` are fields of :class:`~pendubot_env.config.TaskConfig` (the others keep their
    defaults; ``inspect.signature`` lists them all). ``tau_max``, if given, replaces the
    plant's ``params.tau_max``. An unknown keyword is a ``TypeError``; see
    :class:`PendubotTrackEnv`, "Arguments".
    """
    unknown = [name for name in task if name not in _TASK_DEFAULTS]
    if unknown:
        raise TypeError(f"task_spec() got an unexpected keyword argument {unknown[0]!r}")
    plant = as_params(params)
    if tau_max is not None:
        plant = plant.replace(tau_max=check_positive(tau_max, "tau_max"))
    return TaskConfig(**task), plant, as_exo(exo)


#: The defaults of the fields of TaskConfig: the env's task keywords.
_TASK_DEFAULTS = {name: default for name, default, _ in task_fields()}


def _with_task_keywords(fn: Any) -> None:
    """Give ``fn`` (whose ``**task`` takes the fields of TaskConfig) a signature that lists
    them, keyword-only with their defaults, so that ``inspect.signature`` and ``help`` show
    every argument."""
    sig = inspect.signature(fn)
    head = [p for p in sig.parameters.values() if p.kind != inspect.Parameter.VAR_KEYWORD]
    fields = [
        inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default,
                          annotation=f.type)
        for f in dataclasses.fields(TaskConfig)
    ]  # fmt: skip
    fn.__signature__ = sig.replace(parameters=[*head, *fields])


#: The indentation of the body of the env's docstring (where ``{TASK_ARGUMENTS}`` stands).
_DOC_INDENT = " " * 4


def _arguments_table() -> str:
    """The env docstring's table of the task keywords, from the fields of TaskConfig."""
    rows = [("argument", "default", "unit", "range", "meaning")]
    for name, default, spec in task_fields():
        rows.append((f"``{name}``", default_text(default), spec.unit, spec.bounds,
                     spec.description))  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]

    def line(r: tuple[str, ...]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) + " |"

    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    # the placeholder stands at the docstring's indentation: the lines after the first get it
    return ("\n" + _DOC_INDENT).join([line(rows[0]), rule, *(line(r) for r in rows[1:])])


class PendubotTrackEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    r"""Output tracking for the Pendubot around its upright position.

    ## Description

    The Pendubot is a two-link planar arm with a motor at the shoulder only; the elbow is
    passive. The task, from Rivera, Loukianov et al., *Super-twisting sliding mode output
    regulation of the Pendubot*, is to make the elbow angle ``q2`` (the output) track the
    sinusoidal reference ``r = w2`` generated by the exosystem ``dw/dt = S w``,
    ``S = [[0, alpha], [-alpha, 0]]``, while the arm is kept up near its upright equilibrium
    ``(q1, q2) = (pi/2, 0)``. ``q1`` is measured from the horizontal, ``q2`` relative to
    link 1. The paper's case is ``alpha = 0.3`` rad/s with amplitude 1 rad.

    The dynamics are those of :mod:`pendubot_env.model`, integrated by classical RK4 with
    ``substeps`` steps per control period ``dt``, the torque held over the period. The
    exosystem is propagated exactly (closed form) from its initial state. The task is
    specified by the plain-numpy functions of :mod:`pendubot_env.reference`; the env runs
    the compiled kernel that the tests check against them.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the normalised shoulder torque.

    | Num | Action                    | Min | Max | Unit |
    |-----|---------------------------|-----|-----|------|
    | 0   | shoulder torque / tau_max | -1  | 1   | -    |

    The applied torque is ``tau = tau_max * clip(action, -1, 1)`` N m (default
    ``tau_max = 4.0``). Actions outside [-1, 1] are clipped; a NaN or infinite action, or an
    action that is not of shape ``(1,)``, raises ``ValueError``.

    ## Observation Space

    ``Box(OBS_LOW, OBS_HIGH, (6,), float32)``; observations are clipped to the bounds (the
    episode terminates long before the angle bounds are reached).

    | Num | Observation                      | Min          | Max          | Unit  |
    |-----|----------------------------------|--------------|--------------|-------|
    | 0   | ``q1``, shoulder angle from horizontal | -pi/2  | 3 pi/2       | rad   |
    | 1   | ``q2``, elbow angle (the output) | -pi          | pi           | rad   |
    | 2   | ``dq1``                          | -40          | 40           | rad/s |
    | 3   | ``dq2``                          | -40          | 40           | rad/s |
    | 4   | ``w1``, exosystem state          | -pi/2        | pi/2         | rad   |
    | 5   | ``w2``, exosystem state = reference ``r`` | -pi/2 | pi/2       | rad   |

    The observation holds the full state of plant and exosystem, so a policy can act from it
    alone (the super-twisting expert of :mod:`controllers` does).

    ## Rewards

    With the tracking error ``e = q2 - w2``, the posture error ``p = q1 + q2 - pi/2`` (the
    angle of link 2 from the vertical) and the clipped action ``a``:

    .. math::
        r = g \left(c_n e^{-|e|/\sigma} + c_w e^{-|e|/\sigma_w}\right) + c_p k_p - \lambda a^2,
        \qquad k_p = e^{-|p|/\sigma_p}, \qquad r \in [-\lambda, c_n + c_w + c_p]

    with the gate ``g = k_p`` when ``posture_gate`` (v2), else ``g = 1`` (v0, v1).

    | term          | weight (v0, v1 and v2)             | scale                         |
    |---------------|------------------------------------|-------------------------------|
    | tracking      | ``tracking_weight`` (1, 1/3)       | ``tracking_scale`` 0.1 rad    |
    | wide tracking | ``tracking_wide_weight`` (0, 1/3)  | ``tracking_wide_scale`` 0.5 rad |
    | posture       | ``posture_weight`` (0, 1/3)        | ``posture_scale`` 0.3 rad     |
    | torque        | ``torque_weight`` (0.01, 0.01/3)   | -                             |

    The terms are in ``info["reward_tracking"]``, ``info["reward_tracking_wide"]``,
    ``info["reward_posture"]`` and ``info["reward_torque"]`` (weighted: their sum is the
    reward); the positive terms are 0 after a non-finite step.

    **v0** (``tracking_weight`` 1, the new terms at weight 0) rewards tracking alone. Its
    tracking term depends on ``q2`` alone, the elbow angle *relative to link 1*, and a
    termination carries no penalty: the reward is earned while the whole arm falls (``q2``
    follows the reference while ``q1`` drops), which is what RL agents trained on v0 learn.

    **v1** encodes the task: the output on the reference *and* the arm up. The posture term
    rewards link 2 vertical, the family of equilibria on which the zero-dynamics manifold
    lives (``q1 = pi/2 - q2`` balances link 2 over the elbow for every ``q2``); a falling arm
    loses it, and it has a gradient far from upright (scale 0.3 rad). The wide kernel
    (0.5 rad) keeps a tracking gradient where the narrow Laplacian one (0.1 rad, kept for
    precision) is flat, so that a balancing arm is pulled onto the reference. Each positive
    term weighs 1/3, so a step's reward is at most 1 (on the reference with link 2 vertical
    and no torque) and an episode's return at most ``max_episode_steps``. A policy that
    tracks ``q2`` while the arm falls earns at most 2/3 per step once link 2 is off the
    vertical, and only until the fall terminates the episode; one that balances without
    tracking earns at least 1/3 per step for the whole episode
    (``tests/test_reward_v1.py``). The super-twisting expert earns 0.97-0.99 of the maximum
    return of a 30-s episode (the loss is its convergence from the random start) and 0.998
    per step once converged. With PPO's gamma 0.99 (a 1-s horizon, as long as a fall) a
    perfectly tracking fall is still worth more than a balance 1 rad off the reference, but
    less than the solution, which earns the most for every discount. This is the reward of
    the PPO experiments that designed v1 (v0's reward plus the two terms at weight 1) divided by 3.

    **v2** closes that last gap: the tracking terms are multiplied by the posture kernel
    (``posture_gate=True``, the weights of v1), so the output on the reference pays only while
    link 2 is vertical. The reward is still at most 1 per step, and the solution (both
    kernels at 1) earns it; a balance without tracking earns at least 1/3 per step, a tracking
    fall only what its posture kernel leaves, and that ranking now holds for the discounted
    return too: 20 against the balance's 39 with gamma 0.99 on the synthetic trajectories
    of ``tests/test_reward_v2.py``, where v1 gives the fall 54. PPO trained with
    v1 fell into a local optimum on one seed of three: the arm balanced 0.3-0.4 rad RMS off
    the reference for the whole run, earning the 1/3 posture term and part of the wide
    kernel (the experiments that designed v2); gated, the tracking terms are worth learning only
    together with the balance.

    ## Starting State

    ``q1 = pi/2 + U(-a, a)``, ``q2 = U(-a, a)``, ``dq1, dq2 = U(-v, v)`` with
    ``a = init_angle_range`` (default 0.2 rad) and ``v = init_velocity_range`` (default
    0.1 rad/s); the exosystem starts at ``w(0) = amplitude (sin phi, cos phi)`` with the phase
    ``phi ~ U(phase_range)`` (default [0, 2 pi)). All from ``self.np_random``.
    ``reset(options={"state": (q1, q2, dq1, dq2), "exo_state": (w1, w2)})`` sets either
    exactly; the paper's case is ``state=(1.3, 0.2, 0, 0)``, ``exo_state=(0, 1)``.

    Two more options change the task *for one episode* (episodes reset without them use the
    constructor's values again): ``options["params"]``, a
    :class:`~pendubot_env.params.PendubotParams` or a dict of some of its fields, is the plant
    of this episode (its ``tau_max`` is the torque limit of the episode), and
    ``options["exo"]``, an :class:`~pendubot_env.params.ExosystemParams` or a dict, the
    exosystem of this episode (``alpha``, and the ``amplitude`` of the random start).
    They are what the domain-randomisation and reference-variation wrappers of
    :mod:`pendubot_env.wrappers` use. Any other key is a ``ValueError``. A ``reset`` that
    raises leaves the environment as it was (the options are checked before anything,
    the seed included, is changed).

    ## Episode End

    * Termination: ``|q2| >= q2_bound`` (default pi/2, the paper's admissible region, eq. 3),
      ``|q1 - pi/2| >= q1_bound`` (default pi/2: link 1 below the horizontal, the arm has
      fallen), or a non-finite state (a numerical blow-up, e.g. from an extreme ``params``
      or ``tau_max``: the observation then repeats the last finite state and the reward
      is finite). ``info["termination_reason"]`` says which (``""`` while running). The
      observation and the reward are always finite.
    * Truncation: after ``episode_duration`` seconds of simulated time (default 30 s, the
      paper's horizon), whatever ``dt`` is: ``round(episode_duration / dt)`` steps. The
      truncation is done by the environment itself, not by a ``TimeLimit`` wrapper, so that
      it follows ``dt``; ``env.unwrapped.max_episode_steps`` gives the step count.

    ## Info

    Float64 copies of ``state`` (4,), ``exo_state`` (2,), ``reference``, ``tracking_error``,
    ``torque`` (N m, applied over the last period, 0 after reset) and ``time`` (s), plus
    ``reward_tracking``, ``reward_torque`` and ``termination_reason``.

    ## Arguments

    ``gym.make("PendubotTrack-v0", render_mode=None, params=None, exo=None, tau_max=None,
    **task)``; ``"PendubotTrack-v1"`` and ``"-v2"`` take the same arguments with the defaults
    of their rewards (:data:`pendubot_env.config.V1_REWARD`,
    :data:`~pendubot_env.config.V2_REWARD`, passed as registration kwargs;
    ``PendubotTrackEnv(**V2_REWARD)`` is the same env as ``gym.make("PendubotTrack-v2")``).

    * ``params``: :class:`~pendubot_env.params.PendubotParams` (or a dict of its fields) of
      the *plant*.
    * ``exo``: :class:`~pendubot_env.params.ExosystemParams` (``alpha``, ``amplitude``), or
      a dict.
    * ``tau_max``: torque limit, N m; ``None`` takes ``params.tau_max`` (4.0 by default).
    * ``task``: the fields of :class:`~pendubot_env.config.TaskConfig` (this table is
      generated from them):

    {TASK_ARGUMENTS}

    Every argument is validated: a wrong type is a ``TypeError``, a value out of range
    (a non-positive mass, length, inertia or ``dt``, ``lc_i > l_i``, a NaN or inf anywhere,
    an unknown key of a ``params`` or ``exo`` dict) a ``ValueError`` naming the argument.

    ## Version History

    * v0: initial version. Added later without changing any default behaviour: the reset
      options ``params`` and ``exo``; ``reset`` checks ``seed`` (None or an int >= 0). A
      partial ``params`` or ``exo`` dict (of the constructor or of ``reset``) fills the
      missing fields from the env's own plant and exosystem, no longer from the paper's
      defaults. The task's code moved to :mod:`pendubot_env.reference` (specification) and
      one compiled kernel; results changed at the rounding level only. The reward weights
      of v1 became arguments, with defaults that leave v0's rewards bit for bit unchanged.
    * v1: the reward encodes the task (see Rewards): a posture term (link 2 vertical) and a
      wide tracking kernel join v0's tracking term, each of weight 1/3, and the torque
      weight becomes 0.01/3. Dynamics, observations, actions, starts and episode ends are
      v0's, so the suite metrics (RMS error, success) do not change.
    * v2: the tracking terms are gated by the posture kernel (``posture_gate``, see Rewards);
      everything else is v1's.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}  # noqa: RUF012

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        params: PendubotParams | Mapping[str, float] | None = None,
        exo: ExosystemParams | Mapping[str, float] | None = None,
        tau_max: float | None = None,
        **task: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        #: The task (time step, episode length, reward weights, bounds, start).
        self.config: TaskConfig
        self.config, self.params, self.exo = task_spec(
            params=params, exo=exo, tau_max=tau_max, **task
        )
        c = self.config
        self.dt, self.substeps, self.max_episode_steps = c.dt, c.substeps, c.max_episode_steps
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)
        #: The plant and exosystem of the current episode (the constructor's unless the
        #: last reset passed ``options["params"]`` / ``options["exo"]``).
        self.episode_params: PendubotParams = self.params
        self.episode_exo: ExosystemParams = self.exo
        self._batch = PendubotBatch(1, c, self.params, self.exo)
        self._row = np.zeros(1, dtype=np.int64)
        self._needs_reset = True
        self._renderer: Any = None

    def set_reward(self, **changes: Any) -> None:
        """Change the reward's settings from the next step on: ``tracking_scale`` and the other
        reward fields (:data:`~pendubot_env.config.REWARD_FIELDS`), by keyword.

        For a curriculum over the reward (a tracking kernel that narrows during training,
        say). The episode goes on: the dynamics, the observation, the episode's end and the
        start do not read these fields, so only the rewards of the next steps change.
        ``self.config`` becomes the new settings; the registered defaults and ``self.spec`` do
        not change. Through a wrapper: ``env.unwrapped.set_reward(...)``.

        Raises
        ------
        ValueError
            A key that is not a reward field, or a value out of its range; nothing changes.
        TypeError
            A value of the wrong type; nothing changes.
        """
        config = self.config.with_reward(**changes)
        self._batch.set_config(config)
        self.config = config

    @property
    def tau_max(self) -> float:
        """Torque limit of the current episode, N m."""
        return self.episode_params.tau_max

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start a new episode; see the class docstring, "Starting State"."""
        # everything is checked before anything changes: a reset that raises has no effect
        seed = check_seed(seed)
        opts = check_reset_options(options, _OPTION_KEYS)
        params = as_params(opts.get("params"), self.params, "options['params']")
        exo = as_exo(opts.get("exo"), self.exo, "options['exo']")
        x = None if opts.get("state") is None else self.config.check_start_state(opts["state"])
        w = None
        if opts.get("exo_state") is not None:
            w = self.config.check_exo_state(opts["exo_state"])
        super().reset(seed=seed)
        b = self._batch
        if (params, exo) != (self.episode_params, self.episode_exo):
            b.set_task(params, exo)
            self.episode_params, self.episode_exo = params, exo
        # one draw for all five random numbers, exactly as a vector env's sub-env does
        u = self.np_random.random((1, 5))
        self._needs_reset = False
        if x is None and w is None:  # the random start: one compiled call
            obs, values = b.reset_single(u)
            info = _info(values)
        else:
            b.start_rows(
                self._row, u, None if x is None else x[None], None if w is None else w[None]
            )
            obs, info = b.obs[0], b.info_row(0)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply ``tau = tau_max * clip(action, -1, 1)`` for one control period ``dt``."""
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended")
        obs, v = self._batch.step_single(self._action_value(action))
        code = int(v[_CODE])
        truncated = v[_TRUNCATED] != 0.0
        self._needs_reset = code != 0 or truncated
        if self.render_mode == "human":
            self.render()
        return obs, v[_REWARD], code != 0, truncated, _info(v)

    def render(self) -> NDArray[np.uint8] | None:
        """Draw both links and the reference direction of link 2 (pygame, imported lazily)."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or "
                "'human' to gym.make"
            )
            return None
        if self._renderer is None:
            from pendubot_env.rendering import PendubotRenderer

            self._renderer = PendubotRenderer(
                self.params, human=self.render_mode == "human", fps=self.metadata["render_fps"]
            )
        x = tuple(self._batch.s[:4, 0].tolist())
        return self._renderer.draw(x, self.exo_state[1], self.time, self._torque)

    def close(self) -> None:
        """Close the pygame window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -------------------------------------------------------------- helpers
    @property
    def state(self) -> NDArray[np.float64]:
        """Current plant state ``(q1, q2, dq1, dq2)`` (float64 copy)."""
        return self._batch.s[:4, 0].copy()

    @property
    def exo_state(self) -> NDArray[np.float64]:
        """Current exosystem state ``(w1, w2)`` (float64 copy)."""
        return self._batch.exo_state[:, 0].copy()

    @property
    def time(self) -> float:
        """Simulated time since reset, s."""
        return int(self._batch.k[0]) * self.dt

    @property
    def _torque(self) -> float:
        return float(self._batch.tau[0])

    @staticmethod
    def _action_value(action: Any) -> float:
        if type(action) is np.ndarray and action.shape == (1,):  # fast path
            a = float(action[0])
            if math.isfinite(a):
                return a
            raise ValueError(f"action must be finite, got {a}")
        try:
            arr = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"action must be a float array of shape (1,), got {action!r}"
            ) from None
        if arr.shape != (1,):
            raise ValueError(f"action must have shape (1,), got shape {arr.shape}")
        a = float(arr[0])
        if not math.isfinite(a):
            raise ValueError(f"action must be finite, got {a}")
        return a


PendubotTrackEnv.__doc__ = (PendubotTrackEnv.__doc__ or "").replace(
    "{TASK_ARGUMENTS}", _arguments_table()
)
_with_task_keywords(task_spec)
_with_task_keywords(PendubotTrackEnv.__init__)
