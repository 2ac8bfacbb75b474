"""The one table of RL algorithms: name -> class, hyperparameter file, actor, replay buffer,
back-end.

``pendubot train``, :func:`agents.policies.sb3_models.load_agent`, the ``ALGO:PATH`` policy names of
:mod:`agents.policies.registry`, behaviour cloning (:mod:`agents.rl.imitation`) and ``pendubot
tune`` all read :data:`ALGORITHMS`; nothing else lists algorithms. The names are the RL Zoo's
(``rl_zoo3.utils.ALGOS``: RecurrentPPO is ``ppo_lstm``), so that ``--algo`` means the same in
``pendubot train`` and ``python -m rl_zoo3.train`` and one hyperparameter file serves both.

Two back-ends (:data:`BACKENDS`): ``sb3``, the torch algorithms of stable-baselines3 and
sb3-contrib (the ``rl`` extra), and ``sbx``, the JAX re-implementations of SBX (``sbx-rl``, the
``sbx`` extra) of the off-policy ones, named ``sbx_sac``, ``sbx_td3``, ``sbx_tqc`` and
``sbx_crossq``. An SBX model is another file (JAX parameters, not torch weights:
:mod:`agents.policies.sbx_models`), so it has its own name: ``ALGO:PATH`` says which loader
reads the file. The RL Zoo runs SBX under its SB3 names (SBX's ``train_sbx.py`` puts the SBX
classes into ``rl_zoo3.ALGOS``): ``agents/hyperparams/sbx_sac.yml`` is a Zoo file for
``--algo sac`` there, as ``sac.yml`` is for the Zoo's own SAC.

This module imports neither stable-baselines3, torch nor jax (the policy names work without the
RL extra); :meth:`AlgoSpec.sb3_class` imports the class on first use.

Adding an algorithm whose actor is one of :data:`ACTOR_KINDS` is one entry here and one
hyperparameter file ``agents/hyperparams/NAME.yml`` (``docs/architecture.md``).
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from typing import Any

__all__ = ["ACTOR_KINDS", "ALGORITHMS", "ALGO_NAMES", "BACKENDS", "AlgoSpec", "get_algo"]

#: How the deterministic action (for evaluation) and behaviour cloning reach the actor:
#:
#: ``gaussian``
#:     ``policy.mlp_extractor`` + ``action_net``: the Gaussian's mean (PPO); BC trains the
#:     whole policy (and can fit the value head).
#: ``squashed``
#:     ``model.actor(obs, deterministic=True)``: the tanh-squashed mean (SAC, TQC, CrossQ);
#:     BC trains ``model.actor``.
#: ``deterministic``
#:     ``model.actor(obs)`` (TD3); BC trains ``model.actor`` and copies it into
#:     ``actor_target``.
#: ``recurrent``
#:     ``model.predict`` with the LSTM state threaded through ``predict``'s ``state``
#:     (RecurrentPPO); no behaviour cloning (it would need sequences of the expert's data).
ACTOR_KINDS = ("gaussian", "squashed", "deterministic", "recurrent")

#: Where an algorithm's implementation comes from, and the extra that installs it:
#:
#: ``sb3``
#:     stable-baselines3 / sb3-contrib (torch): ``pip install 'pendubot[rl]'``.
#: ``sbx``
#:     SBX (``sbx-rl``, JAX): ``pip install 'pendubot[rl,sbx]'``. The training loop, the replay
#:     buffer and the ``VecEnv`` are SB3's; the networks, their updates and the model file are
#:     JAX's. The deterministic action is the SBX policy's own (``predict``); no behaviour
#:     cloning (it trains torch actors).
BACKENDS = ("sb3", "sbx")
_EXTRAS = {
    "stable_baselines3": ("rl", "stable-baselines3"),
    "sb3_contrib": ("rl", "sb3-contrib"),
    "sbx": ("rl,sbx", "sbx-rl and jax"),
}


@dataclass(frozen=True)
class AlgoSpec:
    """One algorithm of the registry.

    Attributes
    ----------
    name : str
        ``--algo`` and the ``ALGO:PATH`` prefix; the RL Zoo's name.
    cls : str
        ``"module:Class"`` of the algorithm (stable-baselines3, sb3-contrib or sbx).
    policy : str
        The policy alias built by ``pendubot train`` and rebuilt by the loader.
    hyperparams : str
        File name under ``agents/hyperparams/`` (RL Zoo YAML, keyed by env id).
    actor : str
        One of :data:`ACTOR_KINDS`.
    replay_buffer : bool
        Off-policy (replay pre-fill, ``train_freq``/``gradient_steps`` scaled to the envs).
    backend : str
        One of :data:`BACKENDS`.
    lr_schedule : bool
        Whether the learner follows a learning-rate schedule (RL-Zoo's ``lin_X``). SBX 0.28's
        TD3 and CrossQ never update their optimisers' rate, so a schedule would be a
        constant there; ``pendubot train`` refuses it.
    """

    name: str
    cls: str
    policy: str
    hyperparams: str
    actor: str
    replay_buffer: bool
    backend: str = "sb3"
    lr_schedule: bool = True

    def __post_init__(self) -> None:
        if self.actor not in ACTOR_KINDS:
            raise ValueError(f"{self.name}: actor must be one of {ACTOR_KINDS}, got {self.actor!r}")
        if self.backend not in BACKENDS:
            raise ValueError(
                f"{self.name}: backend must be one of {BACKENDS}, got {self.backend!r}"
            )

    @property
    def module(self) -> str:
        """The module that defines the class (``cls`` before its colon: ``"sbx"``, ...)."""
        return self.cls.partition(":")[0]

    def sb3_class(self) -> Any:
        """The algorithm class (imports stable-baselines3, sb3-contrib or sbx and jax)."""
        module, _, name = self.cls.partition(":")
        try:
            return getattr(importlib.import_module(module), name)
        except ImportError as exc:
            extra, what = _EXTRAS.get(module.split(".")[0], ("rl", module))
            raise ImportError(
                f"algorithm {self.name} needs {module}: pip install 'pendubot[{extra}]' "
                f"({what}): {exc}"
            ) from exc

    def missing_extra(self) -> str | None:
        """Why the class cannot be imported here, one line naming the extra to install, or
        ``None`` if its package is installed; found without importing it
        (``importlib.util.find_spec``: no jax is imported to know that SBX is there)."""
        top = self.module.split(".")[0]
        try:
            found = importlib.util.find_spec(top) is not None
        except (ImportError, ValueError):  # a broken or half-imported package
            found = False
        if found:
            return None
        extra, what = _EXTRAS.get(top, ("rl", top))
        return f"algorithm {self.name} needs {top}: pip install 'pendubot[{extra}]' ({what})"

    @property
    def supports_bc(self) -> bool:
        """Behaviour cloning reaches this actor (every SB3 kind but ``recurrent``; not SBX's
        JAX actors)."""
        return self.actor != "recurrent" and self.backend == "sb3"


_ENTRIES = (
    AlgoSpec("ppo", "stable_baselines3:PPO", "MlpPolicy", "ppo.yml", "gaussian", False),
    AlgoSpec("sac", "stable_baselines3:SAC", "MlpPolicy", "sac.yml", "squashed", True),
    AlgoSpec("td3", "stable_baselines3:TD3", "MlpPolicy", "td3.yml", "deterministic", True),
    AlgoSpec("tqc", "sb3_contrib:TQC", "MlpPolicy", "tqc.yml", "squashed", True),
    AlgoSpec("crossq", "sb3_contrib:CrossQ", "MlpPolicy", "crossq.yml", "squashed", True),
    AlgoSpec(
        "ppo_lstm",
        "sb3_contrib:RecurrentPPO",
        "MlpLstmPolicy",
        "ppo_lstm.yml",
        "recurrent",
        False,
    ),
    # SBX (JAX): the off-policy algorithms again, faster on this CPU (docs/rl.md, "The SBX
    # back-end": benchmarks/bench_offpolicy.py)
    AlgoSpec("sbx_sac", "sbx:SAC", "MlpPolicy", "sbx_sac.yml", "squashed", True, "sbx"),
    AlgoSpec(
        "sbx_td3",
        "sbx:TD3",
        "MlpPolicy",
        "sbx_td3.yml",
        "deterministic",
        True,
        "sbx",
        lr_schedule=False,
    ),
    AlgoSpec("sbx_tqc", "sbx:TQC", "MlpPolicy", "sbx_tqc.yml", "squashed", True, "sbx"),
    AlgoSpec(
        "sbx_crossq",
        "sbx:CrossQ",
        "MlpPolicy",
        "sbx_crossq.yml",
        "squashed",
        True,
        "sbx",
        lr_schedule=False,
    ),
)

#: Algorithm name -> its entry, in table order.
ALGORITHMS: dict[str, AlgoSpec] = {spec.name: spec for spec in _ENTRIES}
#: The names, in table order.
ALGO_NAMES: tuple[str, ...] = tuple(ALGORITHMS)


def get_algo(name: object) -> AlgoSpec:
    """The registry entry of ``name`` (case-insensitive); ``ValueError`` names the choices."""
    if not isinstance(name, str) or name.lower() not in ALGORITHMS:
        raise ValueError(f"algo must be one of {list(ALGO_NAMES)}, got {name!r}")
    return ALGORITHMS[name.lower()]
