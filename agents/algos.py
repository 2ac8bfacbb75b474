"""The one table of RL algorithms: name -> SB3 class, hyperparameter file, actor, replay buffer.

``pendubot train``, :func:`agents.policies.sb3_models.load_agent`, the ``ALGO:PATH`` policy names of
:mod:`agents.policies.registry`, behaviour cloning (:mod:`agents.rl.imitation`) and ``pendubot
tune`` all read :data:`ALGORITHMS`; nothing else lists algorithms. The names are the RL Zoo's
(``rl_zoo3.utils.ALGOS``: RecurrentPPO is ``ppo_lstm``), so that ``--algo`` means the same in
``pendubot train`` and ``python -m rl_zoo3.train`` and one hyperparameter file serves both.

This module imports neither stable-baselines3 nor torch (the policy names work without the RL
extra); :meth:`AlgoSpec.sb3_class` imports the class on first use.

Adding an algorithm whose actor is one of :data:`ACTOR_KINDS` is one entry here and one
hyperparameter file ``agents/hyperparams/NAME.yml`` (``docs/architecture.md``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

__all__ = ["ACTOR_KINDS", "ALGORITHMS", "ALGO_NAMES", "AlgoSpec", "get_algo"]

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


@dataclass(frozen=True)
class AlgoSpec:
    """One algorithm of the registry.

    Attributes
    ----------
    name : str
        ``--algo`` and the ``ALGO:PATH`` prefix; the RL Zoo's name.
    cls : str
        ``"module:Class"`` of the SB3 (or sb3-contrib) algorithm.
    policy : str
        The policy alias built by ``pendubot train`` and rebuilt by the loader.
    hyperparams : str
        File name under ``agents/hyperparams/`` (RL Zoo YAML, keyed by env id).
    actor : str
        One of :data:`ACTOR_KINDS`.
    replay_buffer : bool
        Off-policy (replay pre-fill, ``train_freq``/``gradient_steps`` scaled to the envs).
    """

    name: str
    cls: str
    policy: str
    hyperparams: str
    actor: str
    replay_buffer: bool

    def __post_init__(self) -> None:
        if self.actor not in ACTOR_KINDS:
            raise ValueError(f"{self.name}: actor must be one of {ACTOR_KINDS}, got {self.actor!r}")

    def sb3_class(self) -> Any:
        """The algorithm class (imports stable-baselines3 / sb3-contrib)."""
        module, _, name = self.cls.partition(":")
        try:
            return getattr(importlib.import_module(module), name)
        except ImportError as exc:
            extra = "rl" if module.startswith("stable_baselines3") else "rl (sb3-contrib)"
            raise ImportError(
                f"algorithm {self.name} needs {module}: pip install 'pendubot[rl]' ({extra}): {exc}"
            ) from exc

    @property
    def supports_bc(self) -> bool:
        """Behaviour cloning reaches this actor (every kind but ``recurrent``)."""
        return self.actor != "recurrent"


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
