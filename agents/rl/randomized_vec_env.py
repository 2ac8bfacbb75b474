"""Domain randomisation and reference variation on the batched SB3 ``VecEnv``.

:class:`~agents.rl.vec_env.PendubotSB3VecEnv` runs one task (one plant, one exosystem) on
all its rows: the compiled kernel reads the task as one record. :class:`RandomizedSB3VecEnv`
runs ``n_groups`` of them side by side, each group with its own plant and exosystem, and
draws every group's task anew at the start of each *block* of ``block_steps`` control
periods (by default the training episode's length). The draws come from the package's own wrappers,
:class:`pendubot_env.wrappers.DomainRandomization` (plant parameters) and
:class:`pendubot_env.wrappers.ReferenceVariation` (frequency and amplitude of the reference),
applied to a template env that serves as the sampler, so the distributions are theirs.

Semantics
---------
* Within a block a group's rows behave exactly as
  :class:`~agents.rl.vec_env.PendubotSB3VecEnv`'s (same-step autoreset,
  ``terminal_observation``, ``TimeLimit.truncated``); a row that terminates
  restarts on its group's current task.
* At a block's end every row of every group ends its episode: a row that did not end by
  itself is reported as truncated (``dones[i]`` True, ``infos[i]["TimeLimit.truncated"]``
  True, its ``terminal_observation``), so SB3 bootstraps its value as for a time limit; then
  the groups get their new tasks and all rows restart. With ``block_steps`` equal to the
  episode length, a row that never terminated ends there by its own time limit anyway.
* ``row_alpha`` and ``row_params`` hold each row's current exosystem frequency and
  plant (what a regulator that is told the exosystem, such as the residual agent's expert,
  needs; see :mod:`agents.policies.residual`).

:class:`TrainingRandomization` is the ``domain_randomization`` hyperparameter of
``pendubot train`` (any algorithm): the ranges, the group count and the held-out plants,
validated, with :data:`DEFAULT_RANDOMIZATION` (``domain_randomization: true``) covering the
benchmark suite's reference and plant categories (``docs/rl.md``, "Domain randomisation").

Why groups and not per-row tasks: the kernels take one task record per call; per-row records
would change the compiled kernels, which the reference tests pin. ``benchmarks/bench_residual.py``
measures the env-steps/s of this VecEnv against single Gymnasium envs wrapped in the two
wrappers under ``DummyVecEnv``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from agents.rl.vec_env import PendubotSB3VecEnv
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import check_int
from pendubot_env.wrappers import DomainRandomization, ReferenceVariation

__all__ = ["DEFAULT_RANDOMIZATION", "RandomizedSB3VecEnv", "TrainingRandomization"]

#: ``domain_randomization: true``: the ranges of every draw (uniform; ``docs/rl.md``, "Domain
#: randomisation"). Masses and link lengths x[0.8, 1.2] (each link's centre of mass moves with
#: its length: ``tied``), inertias x[0.8, 1.6], viscous friction in [0, 0.015] N m s, the
#: reference's frequency in [0.15, 0.6] rad/s and amplitude in [0.5, 1.3] rad: they hold
#: every condition of the benchmark suite's ``reference`` and ``plant`` categories
#: (:func:`agents.evaluation.suite.default_suite`: masses x0.8 and x1.2, inertias x1.5,
#: ``lc2`` x1.1, friction 0.01; alpha 0.15 and 0.6, amplitude 0.5 and 1.3).
DEFAULT_RANDOMIZATION: dict[str, Any] = {
    "scale_ranges": {"m1": [0.8, 1.2], "m2": [0.8, 1.2], "l1": [0.8, 1.2], "l2": [0.8, 1.2],
                     "I1": [0.8, 1.6], "I2": [0.8, 1.6]},
    "tied": {"lc1": "l1", "lc2": "l2"},
    "value_ranges": {"mu1": [0.0, 0.015], "mu2": [0.0, 0.015]},
    "alpha": [0.15, 0.6],
    "amplitude": [0.5, 1.3],
    "groups": 8,
    "eval_plants": 4,
}  # fmt: skip


def _pair(value: Any, where: str) -> list[float]:
    """``[low, high]`` of two real numbers (their order and range are the wrappers' checks)."""
    ok = isinstance(value, list | tuple) and len(value) == 2
    if not ok or any(isinstance(x, bool) or not isinstance(x, int | float) for x in value):
        raise TypeError(f"domain_randomization.{where} must be [low, high], got {value!r}")
    return [float(value[0]), float(value[1])]


def _pair_or_none(value: Any, name: str) -> list[float] | float | None:
    """``alpha``/``amplitude``: None (the env's), a number, or a ``[low, high]`` list."""
    if value is None:
        return None
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, list | tuple):
        raise TypeError(
            f"domain_randomization.{name} must be [low, high], a number or null, got {value!r}"
        )
    return _pair(value, name)


def _count(value: Any, name: str, minimum: int) -> int:
    """An integer >= ``minimum`` (an integral float too)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"domain_randomization.{name} must be an integer, got {value!r}")
    if not float(value).is_integer() or int(value) < minimum:
        raise ValueError(
            f"domain_randomization.{name} must be an integer >= {minimum}, got {value!r}"
        )
    return int(value)


def _ranges(value: Any, name: str) -> dict[str, list[float]]:
    """A mapping ``field -> [low, high]`` as plain data (the wrapper checks the values)."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(
            f"domain_randomization.{name} must be a mapping field -> [low, high], got {value!r}"
        )
    return {str(k): _pair(v, f"{name}.{k}") for k, v in value.items()}


@dataclass(frozen=True)
class TrainingRandomization:
    """The ``domain_randomization`` hyperparameter: train on :class:`RandomizedSB3VecEnv`.

    Attributes
    ----------
    scale_ranges, value_ranges, tied : dict
        :class:`~pendubot_env.wrappers.DomainRandomization`'s plant ranges (factors of, and
        values for, ``PendubotParams`` fields; fields scaled with another's factor).
    alpha, amplitude : [low, high], float or None
        :class:`~pendubot_env.wrappers.ReferenceVariation`'s reference frequency (rad/s) and
        amplitude (rad); None keeps the env's.
    groups : int
        Plants and references at a time (``n_envs`` must be a multiple): each group's are
        drawn anew at every training episode's end.
    eval_plants : int
        Randomised plants (drawn from the same ranges, seed
        :data:`agents.rl.callbacks.EVAL_SEED`) on which the held-out evaluation runs, next
        to the nominal one, so ``best_model.zip`` is chosen on perturbed plants too.
    """

    scale_ranges: dict[str, list[float]]
    value_ranges: dict[str, list[float]]
    tied: dict[str, str]
    alpha: list[float] | float | None
    amplitude: list[float] | float | None
    groups: int
    eval_plants: int

    @classmethod
    def from_hyperparam(cls, value: Any) -> TrainingRandomization | None:
        """The hyperparameter's value checked: ``false``/``null`` (off: None), ``true``
        (:data:`DEFAULT_RANDOMIZATION`) or a mapping of some of its keys (the defaults with
        these replaced). A bad value is a one-line ``ValueError`` or ``TypeError``."""
        if value is None or value is False:
            return None
        if value is True:
            value = {}
        if not isinstance(value, Mapping):
            raise TypeError(
                f"domain_randomization must be true, false or a mapping of "
                f"{sorted(DEFAULT_RANDOMIZATION)}, got {value!r}"
            )
        unknown = sorted(set(value) - set(DEFAULT_RANDOMIZATION))
        if unknown:
            raise ValueError(
                f"domain_randomization: unknown key(s) {unknown}; allowed: "
                f"{sorted(DEFAULT_RANDOMIZATION)}"
            )
        v = {**DEFAULT_RANDOMIZATION, **value}
        tied = v["tied"] or {}
        if not isinstance(tied, Mapping):
            raise TypeError("domain_randomization.tied must be a mapping field -> field")
        out = cls(
            scale_ranges=_ranges(v["scale_ranges"], "scale_ranges"),
            value_ranges=_ranges(v["value_ranges"], "value_ranges"),
            tied={str(k): t for k, t in tied.items()},
            alpha=_pair_or_none(v["alpha"], "alpha"),
            amplitude=_pair_or_none(v["amplitude"], "amplitude"),
            groups=_count(v["groups"], "groups", 1),
            eval_plants=_count(v["eval_plants"], "eval_plants", 0),
        )
        out.sampler(PendubotTrackEnv())  # the wrappers' own checks of the ranges
        return out

    def to_hyperparam(self) -> dict[str, Any]:
        """Plain data (what ``config.json`` and a sweep's ``sweep.json`` record)."""
        return {
            "scale_ranges": {k: list(r) for k, r in self.scale_ranges.items()},
            "tied": dict(self.tied),
            "value_ranges": {k: list(r) for k, r in self.value_ranges.items()},
            "alpha": self.alpha if not isinstance(self.alpha, list) else list(self.alpha),
            "amplitude": (
                self.amplitude if not isinstance(self.amplitude, list) else list(self.amplitude)
            ),
            "groups": self.groups,
            "eval_plants": self.eval_plants,
        }

    def plant_ranges(self) -> dict[str, Any]:
        """:class:`~pendubot_env.wrappers.DomainRandomization`'s keyword arguments."""
        return {
            "scale_ranges": {k: (r[0], r[1]) for k, r in self.scale_ranges.items()},
            "value_ranges": {k: (r[0], r[1]) for k, r in self.value_ranges.items()},
            "tied": dict(self.tied),
        }

    def vec_env_kwargs(self) -> dict[str, Any]:
        """:class:`RandomizedSB3VecEnv`'s keyword arguments (but the env's)."""

        def pair(x: list[float] | float | None) -> tuple[float, float] | float | None:
            return (x[0], x[1]) if isinstance(x, list) else x

        return {
            "n_groups": self.groups,
            **self.plant_ranges(),
            "alpha": pair(self.alpha),
            "amplitude": pair(self.amplitude),
        }

    def sampler(self, env: PendubotTrackEnv) -> ReferenceVariation:
        """The two wrappers around ``env``, with these ranges (a bad range: one-line
        ``ValueError``/``TypeError`` prefixed ``domain_randomization``)."""
        kw = self.vec_env_kwargs()
        try:
            dr = DomainRandomization(env, **self.plant_ranges())
            return ReferenceVariation(dr, alpha=kw["alpha"], amplitude=kw["amplitude"])
        except ValueError as err:
            raise ValueError(f"domain_randomization: {err}") from None
        except TypeError as err:
            raise TypeError(f"domain_randomization: {err}") from None


class RandomizedSB3VecEnv(VecEnv):
    """``num_envs`` PendubotTrack tasks in ``n_groups`` groups with randomised plants and
    references, as one SB3 ``VecEnv`` (module docstring).

    Parameters
    ----------
    num_envs : int
        Rows in all; a multiple of ``n_groups``.
    n_groups : int
        Groups (tasks drawn at once), >= 1.
    scale_ranges, value_ranges, tied : mapping, optional
        :class:`~pendubot_env.wrappers.DomainRandomization`'s ranges (factors of, and values
        for, ``PendubotParams`` fields) and its fields scaled with another's factor; no
        ranges: the plant stays the env's.
    alpha, amplitude : float or (low, high), optional
        :class:`~pendubot_env.wrappers.ReferenceVariation`'s frequency (rad/s) and
        amplitude (rad); ``None`` keeps the env's.
    block_steps : int, optional
        Control periods between draws (default: the episode's length).
    full_info, episode_info : bool
        As for :class:`~agents.rl.vec_env.PendubotSB3VecEnv`.
    **env_kwargs
        The keyword arguments of :class:`pendubot_env.env.PendubotTrackEnv`.
    """

    def __init__(
        self,
        num_envs: int,
        *,
        n_groups: int,
        scale_ranges: Mapping[str, tuple[float, float]] | None = None,
        value_ranges: Mapping[str, tuple[float, float]] | None = None,
        tied: Mapping[str, str] | None = None,
        alpha: float | tuple[float, float] | None = None,
        amplitude: float | tuple[float, float] | None = None,
        block_steps: int | None = None,
        full_info: bool = False,
        episode_info: bool = False,
        **env_kwargs: Any,
    ) -> None:
        n = check_int(num_envs, "num_envs")
        g = check_int(n_groups, "n_groups")
        if n % g:
            raise ValueError(f"num_envs ({n}) must be a multiple of n_groups ({g})")
        self.template = PendubotTrackEnv(**env_kwargs)
        sampler: Any = DomainRandomization(
            self.template, scale_ranges=scale_ranges, value_ranges=value_ranges, tied=tied
        )
        self.sampler = ReferenceVariation(sampler, alpha=alpha, amplitude=amplitude)
        steps = self.template.config.max_episode_steps
        self.block_steps = steps if block_steps is None else check_int(block_steps, "block_steps")
        self.n_groups = g
        self.group_size = n // g
        self.groups = [
            PendubotSB3VecEnv(
                self.group_size, full_info=full_info, episode_info=episode_info, **env_kwargs
            )
            for _ in range(g)
        ]
        super().__init__(n, self.template.observation_space, self.template.action_space)
        self.full_info = bool(full_info)
        self.episode_info = bool(episode_info)
        self._slices = [slice(i * self.group_size, (i + 1) * self.group_size) for i in range(g)]
        self._sampler_seed: int | None = None
        self._k = 0
        self._actions: NDArray[Any] | None = None
        #: Each row's exosystem frequency (rad/s) and plant, for the current block.
        self.row_alpha = np.full(n, self.template.exo.alpha)
        self.row_params: list[PendubotParams] = [self.template.params] * n
        #: The tasks of the current block, one per group.
        self.tasks: list[tuple[PendubotParams, ExosystemParams]] = []

    # ------------------------------------------------------------------ tasks
    def _draw_tasks(self) -> None:
        """A new plant and exosystem for every group (from the wrappers' generators)."""
        self.tasks = []
        for i, venv in enumerate(self.groups):
            seed, self._sampler_seed = self._sampler_seed, None
            _, info = self.sampler.reset(seed=seed)
            params, exo = info["plant_params"], info["exo_params"]
            venv.batch.set_task(params, exo)
            self.tasks.append((params, exo))
            s = self._slices[i]
            self.row_alpha[s] = exo.alpha
            self.row_params[s] = [params] * self.group_size

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> NDArray[np.float32]:
        """Draw the groups' tasks and reset every row (with the seeds of :meth:`seed`)."""
        self._draw_tasks()
        obs: list[NDArray[Any]] = []
        for i, venv in enumerate(self.groups):
            s = self._slices[i]
            first = self._seeds[s.start] if self._seeds else None
            if first is not None:
                venv.seed(int(first))  # its rows get first + j, i.e. seed + i overall
            obs.append(np.asarray(venv.reset()))
        self._k = 0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate(obs)

    def step_async(self, actions: NDArray[Any]) -> None:
        """Store the actions, shape (N, 1) (or (N,))."""
        a = np.asarray(actions)
        self._actions = a.reshape(self.num_envs, 1) if a.ndim == 1 else a

    def step_wait(self) -> VecEnvStepReturn:
        """Step every group; at a block's end, end every episode and draw new tasks."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs_l: list[NDArray[Any]] = []
        rew_l: list[NDArray[Any]] = []
        done_l: list[NDArray[Any]] = []
        infos: list[dict[str, Any]] = []
        for venv, s in zip(self.groups, self._slices, strict=True):
            venv.step_async(self._actions[s])
            o, r, d, inf = venv.step_wait()
            obs_l.append(np.asarray(o))
            rew_l.append(r)
            done_l.append(d)
            infos.extend(inf)
        self._actions = None
        obs, rewards, dones = np.concatenate(obs_l), np.concatenate(rew_l), np.concatenate(done_l)
        self._k += 1
        if self._k % self.block_steps == 0:
            for i in np.flatnonzero(~dones).tolist():
                g, j = divmod(i, self.group_size)
                b = self.groups[g].batch
                if self.episode_info and not self.full_info:
                    infos[i] = {**b.info_row(j), **infos[i]}
                infos[i]["TimeLimit.truncated"] = True
                infos[i]["terminal_observation"] = obs[i].copy()
            dones = np.ones(self.num_envs, dtype=np.bool_)
            self._draw_tasks()
            obs = obs.copy()
            for venv, s in zip(self.groups, self._slices, strict=True):
                rows = np.arange(self.group_size)
                venv.batch.reset_rows(rows)
                obs[s] = venv.batch.obs
        return obs, rewards, dones, infos

    def set_reward(self, **changes: Any) -> None:
        """Change every row's reward settings from the next step on (the template's
        :meth:`~pendubot_env.env.PendubotTrackEnv.set_reward`; its errors, before any
        change). The episodes and the drawn tasks go on."""
        self.template.set_reward(**changes)
        for venv in self.groups:
            venv.set_reward(**changes)

    def close(self) -> None:
        """Nothing to release."""

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds ``seed + i`` for the rows (SB3's convention) and ``seed`` for the task
        sampler, used by the next :meth:`reset`."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**32 - 1))
        self._seeds = [seed + i for i in range(self.num_envs)]
        self._sampler_seed = int(seed)
        return list(self._seeds)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the template env, once per selected row."""
        value = getattr(self.template, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Not supported: the task of a row is the randomisation's."""
        raise AttributeError(f"{type(self).__name__} does not set attributes ({attr_name!r})")

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the template env, once per selected row."""
        fn = getattr(self.template, method_name)
        return [fn(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """No Gymnasium wrappers around the rows."""
        return [False for _ in self._indices(indices)]

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
