"""Every policy of the comparison by name: the expert, the baselines and SB3 agents.

A policy name is one of :data:`POLICY_NAMES` (controllers built here with the controller's
*nominal* model, whatever the plant) or ``"ALGO:PATH"`` for a stable-baselines3 model file
(``ppo:runs/ppo/model.zip``, ``sac:...``, ``tqc:...``: any name of
:data:`agents.algos.ALGORITHMS`), or ``"shipped:NAME"`` for an agent
shipped with the package (:func:`agents.policies.sb3_models.shipped_agents`). Everything returned
satisfies SB3's ``predict`` protocol (:class:`agents.policies.base.Policy`) and takes the env's raw
observation ``(q1, q2, dq1, dq2, w1, w2)``.

====================  ====================================================================
name                  policy
====================  ====================================================================
expert                super-twisting expert: computed order-5 manifold, the paper's gains,
                      implicit discretisation (the package's recommended design at dt 0.01)
expert-paper          the paper's design as printed: cubic manifold (eq. 25), the paper's
                      gains, explicit super-twisting (what ``pendubot reproduce`` runs)
first-order-smc       first-order sliding mode ``tau = -K sign(sigma)`` on the expert's surface
block-control         block-control linearisation without sliding mode, sigma' = -5 sigma
nonlinear-regulator   classical nonlinear regulator: manifold + steady-state input + LQR
linear-regulator      classical linear regulator: Francis equations at upright + LQR
zero                  zero torque
====================  ====================================================================
"""

from __future__ import annotations

import functools
import re
import warnings
from collections.abc import Sequence
from pathlib import Path

from agents.algos import ALGO_NAMES, ALGORITHMS
from agents.policies.base import Policy
from agents.policies.classical import CONTROLLERS
from controllers.manifold import PAPER_ALPHA
from pendubot_env.params import PendubotParams
from pendubot_env.validation import check_positive

__all__ = [
    "POLICY_NAMES",
    "SB3_ALGOS",
    "available_policies",
    "check_distinct",
    "describe_policy",
    "file_stem",
    "make_policy",
    "policy_label",
    "policy_labels",
    "unavailable_shipped",
]

#: The controllers available by name, in table order.
POLICY_NAMES: tuple[str, ...] = tuple(CONTROLLERS)


#: Algorithms accepted in ``"ALGO:PATH"`` (the registry, :data:`agents.algos.ALGORITHMS`).
SB3_ALGOS: tuple[str, ...] = ALGO_NAMES


#: What a user without the RL extra is told when a policy needs it.
RL_EXTRA_HINT = "needs the RL extra (stable-baselines3, torch): pip install 'pendubot[rl]'"


def _shipped() -> dict[str, Path]:
    try:
        from agents.policies.sb3_models import shipped_agents
    except ImportError:  # the RL extra (stable-baselines3, torch) is not installed
        return {}
    return dict(shipped_agents())


def unavailable_shipped() -> dict[str, str]:
    """The shipped agents that cannot load here: ``"shipped:NAME"`` -> one line saying why
    (their algorithm's extra is not installed: an SBX agent without ``pip install
    'pendubot[rl,sbx]'``, :meth:`agents.algos.AlgoSpec.missing_extra`). Empty without the RL
    extra (then no agent is shipped at all, :func:`available_policies`)."""
    try:
        from agents.policies.sb3_models import shipped_algorithms
    except ImportError:  # the RL extra (stable-baselines3, torch) is not installed
        return {}
    out = {}
    for name, algo in shipped_algorithms().items():
        spec = ALGORITHMS.get(algo)
        why = None if spec is None else spec.missing_extra()  # an unknown one: its load says
        if why is not None:
            out[f"shipped:{name}"] = why
    return out


def _rl_extra_installed() -> bool:
    try:
        import agents.policies.sb3_models  # noqa: F401
    except ImportError:
        return False
    return True


def _shipped_name(rest: str) -> str | None:
    """The manifest name of a shipped agent given by name or by file name.

    ``shipped:bc+dagger`` and ``shipped:bc_dagger`` (the file ``bc_dagger.zip``, with or without
    ``.zip``) are the same agent; names are matched exactly, file names case-insensitively.
    """
    shipped = _shipped()
    if rest in shipped:
        return rest
    stem = rest[:-4] if rest.lower().endswith(".zip") else rest
    for name, path in shipped.items():
        if path.stem.lower() == stem.lower():
            return name
    return None


def _split(name: str) -> tuple[str, str]:
    if not isinstance(name, str):
        raise TypeError(f"policy name must be a str, got {type(name).__name__}")
    if name in CONTROLLERS:
        return "controller", name
    prefix, sep, rest = name.partition(":")
    if sep and prefix in SB3_ALGOS and rest:
        return prefix, rest
    if sep and prefix == "shipped" and rest:
        return "shipped", rest
    raise ValueError(
        f"unknown policy {name!r}: expected one of {list(POLICY_NAMES)}, "
        f"'ALGO:PATH' with ALGO in {list(SB3_ALGOS)}, or 'shipped:NAME'"
    )


def policy_label(name: str) -> str:
    """A short label for tables and plots (``"ppo:runs/x/model.zip"`` -> ``"ppo (x)"``).

    Two SB3 files in directories of the same name get the same short label: label a list of
    policies with :func:`policy_labels`, which makes the labels unique.
    """
    kind, rest = _split(name)
    if kind == "controller":
        return name
    if kind == "shipped":
        return f"{_shipped_name(rest) or rest} (shipped)"
    parent = Path(rest).parent.name or Path(rest).stem
    return f"{kind} ({parent})"


def _identity(name: str) -> tuple[str, str]:
    """What a policy name designates: the controller, the shipped agent or the resolved
    model file (``DIR`` means ``DIR/model.zip``, ``X`` means ``X.zip`` as in loading)."""
    kind, rest = _split(name)
    if kind == "controller":
        return kind, rest
    if kind == "shipped":
        return kind, _shipped_name(rest) or rest
    p = Path(rest).expanduser()
    if p.is_dir():
        p = p / "model.zip"
    elif not p.exists() and p.suffix != ".zip" and p.with_name(p.name + ".zip").exists():
        p = p.with_name(p.name + ".zip")
    return "file", str(p.resolve())


def check_distinct(names: Sequence[str]) -> list[str]:
    """Check that ``names`` are valid and designate distinct policies; return them as a list.

    Raises
    ------
    ValueError
        An unknown name, no name at all, or two names for the same policy (the same name
        twice, ``ppo:DIR`` and ``ppo:DIR/model.zip``, ``shipped:bc+dagger`` and
        ``shipped:bc_dagger``, ...): their results would overwrite each other.
    TypeError
        A name that is not a str, or ``names`` given as one str.
    """
    if isinstance(names, str):
        raise TypeError("policies must be a sequence of names, not one str")
    names = list(names)
    if not names:
        raise ValueError("no policy given")
    seen: dict[tuple[str, str], str] = {}
    for n in names:
        key = _identity(n)
        if key in seen:
            same = "twice" if seen[key] == n else f"as {seen[key]!r} and {n!r}"
            raise ValueError(f"policy {n!r} is given {same}; give each policy once")
        seen[key] = n
    return names


def policy_labels(names: Sequence[str]) -> list[str]:
    """Unique labels for ``names`` (distinct policies, see :func:`check_distinct`).

    Each is :func:`policy_label`; SB3 files whose short labels collide are labelled with as
    many trailing path components as it takes to tell them apart (``ppo (a/cli)``,
    ``ppo (b/cli)``), and, failing that, numbered.
    """
    names = check_distinct(names)
    labels = [policy_label(n) for n in names]
    for _ in range(64):
        dup = {lab for lab in labels if labels.count(lab) > 1}
        if not dup:
            return labels
        for i, n in enumerate(names):
            if labels[i] in dup:
                labels[i] = _longer_label(n, labels[i])
    counts: dict[str, int] = {}
    out = []
    for lab in labels:
        counts[lab] = counts.get(lab, 0) + 1
        out.append(lab if counts[lab] == 1 else f"{lab} #{counts[lab]}")
    return out


def _longer_label(name: str, label: str) -> str:
    kind = _split(name)[0]
    if kind in ("controller", "shipped"):
        return label
    parts = Path(_identity(name)[1]).parent.parts
    shown = label[len(kind) + 2 : -1].count("/") + 1
    if shown >= len(parts):
        return label
    return f"{kind} ({'/'.join(parts[-(shown + 1) :]).lstrip('/')})"


def file_stem(label: str) -> str:
    """``label`` as a file-name stem: runs of characters other than letters, digits, ``.``,
    ``-``, ``+`` become ``_`` (``"ppo (a/cli)"`` -> ``"ppo_a_cli"``)."""
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", label).strip("_") or "policy"


def describe_policy(name: str) -> str:
    """One line describing the policy."""
    kind, rest = _split(name)
    if kind == "controller":
        return CONTROLLERS[name][0]
    if kind == "shipped":
        return f"shipped RL agent {_shipped_name(rest) or rest!r}"
    return f"stable-baselines3 {kind.upper()} model {rest}"


def available_policies(*, include_shipped: bool = True) -> list[str]:
    """The controllers of :data:`POLICY_NAMES` followed by ``"shipped:NAME"`` for each
    agent shipped with the package that can load here: none if the RL extra is not installed,
    and not those of :func:`unavailable_shipped` (an SBX agent without the ``sbx`` extra)."""
    names = list(POLICY_NAMES)
    if include_shipped:
        skipped = unavailable_shipped()
        names += [f"shipped:{k}" for k in sorted(_shipped()) if f"shipped:{k}" not in skipped]
    return names


@functools.lru_cache(maxsize=16)
def _load_sb3(algo: str, path: str) -> Policy:
    try:
        from agents.policies.sb3_models import load_agent
    except ImportError as exc:  # pragma: no cover - depends on the installed extras
        raise ImportError(f"loading {algo}:{path} {RL_EXTRA_HINT} ({exc})") from exc
    return load_agent(algo, path)


def make_policy(
    name: str,
    *,
    params: PendubotParams | None = None,
    alpha: float = PAPER_ALPHA,
    dt: float = 0.01,
    tau_max: float = 4.0,
) -> Policy:
    """Build the policy called ``name``.

    Parameters
    ----------
    name : str
        One of :data:`POLICY_NAMES`, ``"ALGO:PATH"`` or ``"shipped:NAME"``.
    params : PendubotParams, optional
        The controller's nominal model (default: the paper's). Keep it nominal when the plant
        is perturbed: that is what a robustness test measures. Ignored by SB3 agents.
    alpha : float
        Exosystem frequency the controller is designed for, rad/s (> 0). The regulators
        know the exosystem (it is part of the regulator problem); SB3 agents only see ``w``
        and ignore this, except a residual agent's expert (:mod:`agents.policies.residual`).
    dt : float
        Control period, s (> 0); must be the env's.
    tau_max : float
        Torque limit, N m (> 0); must be the env's.

    Returns
    -------
    Policy
        An object with SB3's ``predict(obs, state, episode_start, deterministic)``.

    Raises
    ------
    ValueError
        Unknown name, bad ``alpha``/``dt``/``tau_max``, unknown shipped agent, or an SB3
        model file that is missing, corrupt or for another env (from
        :func:`agents.policies.sb3_models.load_agent`).
    """
    kind, rest = _split(name)
    alpha = check_positive(alpha, "alpha")
    dt = check_positive(dt, "dt")
    tau_max = check_positive(tau_max, "tau_max")
    if params is None:
        params = PendubotParams()
    if not isinstance(params, PendubotParams):
        raise TypeError(f"params must be a PendubotParams or None, got {type(params).__name__}")
    if kind == "controller":
        return CONTROLLERS[name][1](params, alpha, dt, tau_max)
    if kind == "shipped":
        shipped = _shipped()
        canonical = _shipped_name(rest)
        if canonical is None and not _rl_extra_installed():
            raise ImportError(f"shipped agent {rest!r} {RL_EXTRA_HINT}")
        if canonical is None:
            files = sorted(p.stem for p in shipped.values())
            raise ValueError(
                f"unknown shipped agent {rest!r}; shipped agents: {sorted(shipped) or 'none'}"
                + (f" (or by file name: {files})" if files else "")
            )
        # the algorithm is recorded in the file's metadata
        agent = _load_sb3("auto", str(Path(shipped[canonical])))
    else:
        agent = _load_sb3(kind, rest)
    _warn_if_incompatible(agent, dt)
    with_task = getattr(agent, "with_task", None)
    if with_task is not None:
        # a residual agent (agents.policies.residual), whose expert is told the exosystem as
        # above, or a model that observes the reference frequency (agents.policies.frequency_obs)
        # or whose law's terms are designed for it (agents.policies.law_obs)
        return with_task(alpha=alpha, dt=dt, tau_max=tau_max)
    return agent


def _warn_if_incompatible(agent: Policy, dt: float) -> None:
    """A ``UserWarning`` if the SB3 agent was trained at another control period."""
    check = getattr(agent, "check_compatible", None)
    if check is None:
        return
    try:
        check(dt)
    except ValueError as err:
        # stacklevel 1: one location, so Python shows the warning once per process
        warnings.warn(f"{err}: its actions may not transfer", UserWarning, stacklevel=1)
