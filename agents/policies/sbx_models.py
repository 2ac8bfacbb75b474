"""The model file of an SBX (``sbx-rl``, JAX) agent: its networks' state without a pickle.

SBX's own ``model.save`` writes an SB3 zip whose ``data`` holds the whole policy object,
cloudpickled (the flax modules, the parameters, the optimiser states): loading it unpickles
code. :func:`agents.policies.sb3_models.save_agent` writes an SBX model instead as a zip of

``pendubot.json``
    the package's metadata, as for an SB3 model (its ``"algo"`` an ``sbx_*`` name of
    :data:`agents.algos.ALGORITHMS`, and ``"backend": "sbx"``), with the model's
    ``num_timesteps`` (which an SB3 zip keeps in its ``data``);
``sbx_state.msgpack``
    the policy's train states (:data:`STATE_NAME`): for each ``*_state`` of the policy
    (``actor_state``, ``qf_state``; TQC's ``qf1_state`` and ``qf2_state``) its parameters,
    batch statistics (CrossQ), target parameters and optimiser state, as flax's
    ``msgpack_serialize`` writes nested dicts of arrays: data only, read with
    ``msgpack_restore``, which builds arrays and never runs code.

:func:`load_sbx` builds a fresh model of the recorded policy keywords on the recorded spaces
and restores every state into it, refusing a state whose keys, shapes or dtypes differ from
the fresh model's. This module imports jax and flax: :mod:`agents.policies.sb3_models`
imports it only for an SBX algorithm, and no other module of the package imports jax.

Two costs of JAX are cut here (``pendubot compare`` pays both for the shipped ``sbx_td3``):

- :func:`sbx_action` runs the policy's jitted predict on a batch padded to
  :func:`bucket_size` rows. JAX compiles a jitted function anew for every batch shape it meets,
  and a compacted closed loop (``run_closed_loop(compact=True)`` of
  :mod:`agents.evaluation.batch_rollout`) shrinks its batch as starts fall; padded, a
  batch of any size up to ``2**k`` rows costs at most ``k - 2`` compiles. For the shipped TD3,
  50 batch sizes from 1681 rows down to 89 cost 50 compiles and 6.8 CPU s unpadded, 5 and
  0.6 CPU s padded.
- :func:`load_sbx` builds the fresh model while flax's ``Module.init`` only traces
  (:func:`shapes_only_init`): SBX's constructor initialises every network op by op, and JAX
  compiles each op, for values that the file's states replace right after. Loading the
  shipped TD3 compiled 59 programs in 5.5 CPU s, now 20 in 1.0 CPU s. The optimiser states
  of the policy's train states (flax's ``TrainState.create``) are zeros of their shapes too
  (the shipped CrossQ: 22 programs and 1.16 CPU s, now 10 and 0.64; see
  :func:`shapes_only_init`).

Both measured by ``taskset -c 1 python -m benchmarks.bench_sbx --repeat 2`` (each in a fresh
interpreter, the median of 2; jax, flax and sbx imported before the clock starts, another
1.95 CPU s; load average 7.4 on 2 cores): ``benchmarks/results/bench_sbx/results.json``.
"""

from __future__ import annotations

import threading
import zipfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import flax.linen as nn
import flax.serialization as fs
import flax.traverse_util as ftu
import gymnasium as gym
import jax
import numpy as np
from flax.training.train_state import TrainState

__all__ = [
    "ACTIVATIONS",
    "MIN_BUCKET",
    "STATE_NAME",
    "actor_weights",
    "bucket_size",
    "load_sbx",
    "sbx_action",
    "set_actor_weights",
    "shapes_only_init",
    "state_names",
    "write_sbx",
]

#: The member of the zip that holds the policy's train states.
STATE_NAME = "sbx_state.msgpack"
#: ``policy_kwargs["activation_fn"]`` names and SBX's (flax) functions.
ACTIVATIONS: dict[str, Callable[..., Any]] = {
    "relu": nn.relu,
    "tanh": nn.tanh,
    "elu": nn.elu,
    "gelu": nn.gelu,
    "leaky_relu": nn.leaky_relu,
}
#: The fewest rows :func:`sbx_action` runs the jitted predict on (:func:`bucket_size`).
MIN_BUCKET = 8
#: Held while :func:`shapes_only_init` has replaced ``flax.linen.Module.init``.
_INIT_LOCK = threading.Lock()


def state_names(policy: Any) -> list[str]:
    """The policy's train states, by attribute name (``actor_state``, ``qf_state``, ...)."""
    return sorted(k for k in vars(policy) if k.endswith("_state"))


#: The collections of an actor's train state that :func:`actor_weights` reads: its parameters
#: and, for CrossQ's batch renormalisation, its running statistics.
_ACTOR_COLLECTIONS = ("params", "batch_stats")


def _actor_collections(state: Any) -> dict[str, dict[str, Any]]:
    """The leaves of each of :data:`_ACTOR_COLLECTIONS` that an actor's train state has, by
    path (``"Dense_0/kernel"``)."""
    trees = {name: getattr(state, name, None) for name in _ACTOR_COLLECTIONS}
    return {
        name: ftu.flatten_dict(fs.to_state_dict(tree), sep="/")
        for name, tree in trees.items()
        if tree is not None
    }


def _is_weight(leaf: Any) -> bool:
    """A floating-point leaf (the integer ones, batch renormalisation's step counters and
    bounds, are not weights)."""
    return bool(np.asarray(leaf).dtype.kind == "f")


def actor_weights(model: Any) -> dict[str, np.ndarray]:
    """The SBX policy's actor as float64 arrays, one per floating-point leaf, keyed
    ``"params/Dense_0/kernel"`` (and ``"batch_stats/BatchRenorm_0/mean"``, CrossQ's running
    statistics; its integer step counters are left out).

    Parameters
    ----------
    model
        An SBX model whose policy has an ``actor_state`` (SAC, TQC, CrossQ, TD3).

    Returns
    -------
    dict of str to ndarray
        Copies: changing them does not change the model.
    """
    return {
        f"{name}/{key}": np.array(jax.device_get(leaf), dtype=np.float64)
        for name, flat in _actor_collections(model.policy.actor_state).items()
        for key, leaf in flat.items()
        if _is_weight(leaf)
    }


def set_actor_weights(model: Any, weights: Mapping[str, np.ndarray]) -> None:
    """Put ``weights`` (keyed as :func:`actor_weights` returns them) into the SBX policy's
    actor, each cast to the dtype of the leaf it replaces; the integer leaves, the optimiser's
    state and its step are kept.

    Raises
    ------
    ValueError
        ``weights`` has other keys or shapes than the actor's.
    """
    policy = model.policy
    state = policy.actor_state
    flats = _actor_collections(state)
    names = {
        f"{n}/{k}" for n, flat in flats.items() for k, leaf in flat.items() if _is_weight(leaf)
    }
    if set(weights) != names:
        odd = sorted(set(weights) ^ names)[:3]
        raise ValueError(f"the weights are for another actor (keys {odd} differ)")
    changes: dict[str, Any] = {}
    for name, flat in flats.items():
        for key, leaf in flat.items():
            if not _is_weight(leaf):
                continue
            value = np.asarray(weights[f"{name}/{key}"])
            if value.shape != np.shape(leaf):
                raise ValueError(
                    f"{name}/{key} has shape {value.shape}, the actor's {np.shape(leaf)}"
                )
            flat[key] = jax.device_put(value.astype(np.asarray(leaf).dtype))
        changes[name] = fs.from_state_dict(getattr(state, name), ftu.unflatten_dict(flat, sep="/"))
    policy.actor_state = state.replace(**changes)


def write_sbx(model: Any, path: Path, members: Mapping[str, str]) -> None:
    """Write ``model``'s policy states and the text ``members`` (the metadata) as a zip."""
    policy = model.policy
    state = {name: fs.to_state_dict(getattr(policy, name)) for name in state_names(policy)}
    blob = fs.msgpack_serialize(jax.device_get(state))
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(STATE_NAME, blob)
        for name, text in members.items():
            archive.writestr(name, text)


class _SpacesEnv(gym.Env):
    """An env that only has spaces: what an SBX model is built on to be loaded."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        raise RuntimeError("a loaded model has no env: it only predicts")

    def step(self, action: Any) -> Any:
        raise RuntimeError("a loaded model has no env: it only predicts")


def _leaves(tree: Any) -> list[tuple[tuple[int, ...], str]]:
    """Each leaf's shape and kind of number (a fresh state's step counters are Python ints,
    a restored one's int32 arrays: the same kind)."""
    return [(np.shape(x), np.asarray(x).dtype.kind) for x in jax.tree_util.tree_leaves(tree)]


def _zeros(leaf: jax.ShapeDtypeStruct) -> jax.Array:
    """A zero array of ``leaf``'s shape and dtype, put on the device (no program compiled)."""
    return jax.device_put(np.zeros(leaf.shape, leaf.dtype))


@contextmanager
def shapes_only_init() -> Iterator[None]:
    """A context in which flax's ``Module.init``, called from this thread, returns zeros of the
    shapes and dtypes the real ``init`` would return, and compiles nothing; so does the
    optimiser state of flax's ``TrainState.create`` (``tx.init``, whose zeros JAX compiles
    per shape: loading the shipped CrossQ compiled 22 programs in 1.16 CPU s, now 10 in 0.64;
    ``taskset -c 1 python -m benchmarks.bench_sbx --model agents/shipped/sbx_crossq.zip
    --repeat 2 --sizes 5``, load average 7 on 2 cores).

    The shapes come from ``jax.eval_shape``, which traces ``init`` without running it; the
    real ``init`` runs eagerly, op by op, and JAX compiles each op (39 of the 59 programs that
    loading the shipped TD3 compiled: its actor, critics and their targets). Only for a
    model whose every initialised value is overwritten: :func:`load_sbx` builds its fresh
    model in it and restores the file's states over it (and initialises the optimiser of the
    model's other train states for real). Other threads, and an ``init`` or ``create`` whose
    result holds a typed PRNG key (which has no zero), get the real ones; one thread at a
    time holds the context (a lock), and ``Module.init`` and ``TrainState.create`` are put
    back on leaving it, also on an exception.

    Yields
    ------
    None
    """
    original = nn.Module.init
    owner = threading.get_ident()

    def init(self: nn.Module, rngs: Any, *args: Any, **kwargs: Any) -> Any:
        if threading.get_ident() != owner:
            return original(self, rngs, *args, **kwargs)
        shapes = jax.eval_shape(lambda r, *a: original(self, r, *a, **kwargs), rngs, *args)
        leaves = jax.tree_util.tree_leaves(shapes)
        if any(jax.dtypes.issubdtype(x.dtype, jax.dtypes.extended) for x in leaves):
            return original(self, rngs, *args, **kwargs)
        return jax.tree_util.tree_map(_zeros, shapes)

    create = TrainState.__dict__["create"]  # the classmethod itself
    real_create = create.__func__

    def shapes_only_create(cls: type, *, apply_fn: Any, params: Any, tx: Any, **kwargs: Any) -> Any:
        def real(p: Any) -> Any:
            return real_create(cls, apply_fn=apply_fn, params=p, tx=tx, **kwargs)

        if threading.get_ident() != owner:
            return real(params)
        shapes = jax.eval_shape(lambda p: real(p).opt_state, params)
        leaves = jax.tree_util.tree_leaves(shapes)
        if any(jax.dtypes.issubdtype(x.dtype, jax.dtypes.extended) for x in leaves):
            return real(params)
        opt_state = jax.tree_util.tree_map(_zeros, shapes)
        return cls(step=0, apply_fn=apply_fn, params=params, tx=tx, opt_state=opt_state, **kwargs)

    with _INIT_LOCK:
        nn.Module.init = init  # type: ignore[method-assign]
        TrainState.create = classmethod(shapes_only_create)  # type: ignore[assignment]
        try:
            yield
        finally:
            nn.Module.init = original  # type: ignore[method-assign]
            TrainState.create = create  # type: ignore[method-assign]


def load_sbx(
    cls: type,
    policy: str,
    observation_space: gym.Space,
    action_space: gym.Space,
    policy_kwargs: Mapping[str, Any],
    blob: bytes,
    *,
    num_timesteps: int = 0,
) -> Any:
    """A model of SBX class ``cls`` with the states of ``blob`` (a :data:`STATE_NAME` member)
    and the step count ``num_timesteps`` (the saved model's, which the fresh one would have
    as 0).

    The fresh model is built in :func:`shapes_only_init`: its networks start as zeros of
    their shapes, and every state of its policy (parameters, batch statistics, target
    parameters, optimiser states) is then the file's. The file holds no entropy coefficient
    (SAC's, TQC's and CrossQ's: a state of the model, which only training uses): its
    logarithm starts at zero, where the default ``ent_coef="auto"`` starts it, whatever start
    value the model was configured with.

    Parameters
    ----------
    cls : type
        The SBX algorithm class (``sbx.TD3``, ...).
    policy : str
        Its policy alias (``"MlpPolicy"``).
    observation_space, action_space : gymnasium.Space
        The spaces the model was trained on.
    policy_kwargs : mapping
        The saved ``policy_kwargs`` (activation as a flax function).
    blob : bytes
        The :data:`STATE_NAME` member of the file.
    num_timesteps : int
        The saved model's step count.

    Returns
    -------
    model
        An instance of ``cls``, on CPU, that predicts as the saved model.

    Raises
    ------
    ValueError
        ``blob`` is not a msgpack state, names other states than the model's, or holds
        arrays of other shapes or dtypes than the model's (another net_arch, another
        algorithm's networks).
    """
    with shapes_only_init():  # the states are the file's: no init compiled for them
        model = cls(
            policy,
            _SpacesEnv(observation_space, action_space),
            buffer_size=1,
            learning_starts=0,
            policy_kwargs=dict(policy_kwargs),
            device="cpu",
            verbose=0,
            seed=0,
        )
    try:
        saved = fs.msgpack_restore(blob)
    except Exception as err:  # msgpack's own errors: one line
        raise ValueError(f"{STATE_NAME} is not a msgpack state: {type(err).__name__}") from None
    names = state_names(model.policy)
    if not isinstance(saved, dict) or sorted(saved) != names:
        got = sorted(saved) if isinstance(saved, dict) else type(saved).__name__
        raise ValueError(f"{STATE_NAME} holds {got}, the {cls.__name__} policy has {names}")
    for name in names:
        template = getattr(model.policy, name)
        try:
            restored = fs.from_state_dict(template, saved[name])
        except (KeyError, TypeError, ValueError) as err:
            first = (str(err).strip().splitlines() or [type(err).__name__])[0]
            raise ValueError(f"{STATE_NAME}: {name} does not fit the model: {first}") from None
        if _leaves(restored) != _leaves(template):
            raise ValueError(
                f"{STATE_NAME}: {name} has arrays of other shapes or types than the model's "
                f"(another net_arch or algorithm?)"
            )
        setattr(model.policy, name, restored)
    for name in state_names(model):  # not in the file (the entropy coefficient's): for real
        state = getattr(model, name)
        if isinstance(state, TrainState):
            setattr(model, name, state.replace(opt_state=state.tx.init(state.params)))
    model.num_timesteps = int(num_timesteps)
    return model


def bucket_size(n: int) -> int:
    """The number of rows :func:`sbx_action` runs a batch of ``n`` rows at: the next power of
    two, and at least :data:`MIN_BUCKET`.

    Parameters
    ----------
    n : int
        Rows of the batch, >= 0.

    Returns
    -------
    int
        ``max(MIN_BUCKET, 2**ceil(log2(n)))``: below ``2 n`` rows for ``n > MIN_BUCKET``, and
        ``k - 2`` sizes for all the batches of up to ``2**k`` rows.

    Raises
    ------
    ValueError
        ``n`` is negative.
    """
    if n < 0:
        raise ValueError(f"a batch has n >= 0 rows, got {n}")
    return max(MIN_BUCKET, 1 << max(n - 1, 0).bit_length())


def sbx_action(model: Any, x: np.ndarray) -> np.ndarray:
    """The SBX policy's deterministic action for a batch ``x`` (N, D): ``predict``'s, the
    squashed mean (SAC, TQC, CrossQ, with CrossQ's batch statistics in evaluation mode) or
    TD3's actor, clipped and rescaled to the action space as SBX does.

    The jitted predict runs on :func:`bucket_size` ``(N)`` rows, ``x`` followed by rows of
    zeros, and the first ``N`` actions are returned: JAX compiles it once per batch shape
    (0.14 CPU s for the shipped TD3), so a loop whose batch shrinks (a compacted closed loop)
    compiles it for a few sizes instead of one per size.

    Parameters
    ----------
    model
        An SBX model (``sbx.TD3``, ...), as :func:`load_sbx` returns it.
    x : ndarray, shape (N, D)
        The policy's inputs (normalised already if the model was trained so), float32.

    Returns
    -------
    ndarray, shape (N, action_dim)

    Notes
    -----
    The network's rows never mix (a dense layer, an activation; CrossQ's batch
    renormalisation in evaluation mode uses its running statistics, not the batch's), so the
    padding rows do not change the real ones: tested to the bit, whatever their values. The
    padded batch is another batch size than ``N``, though, and XLA's CPU matrix product may
    sum in another order for it: an action can differ from that of an unpadded call by float32
    rounding. For the shipped TD3 on observations inside the env's box they differed at 70 of
    the batch sizes 1 to 300, by at most 2.4e-7 (two units in the last place at 1), while a
    padded row's action was the same in every batch (``python -m benchmarks.bench_sbx``, on an
    AVX2 CPU).
    Only the deterministic action is padded: a sampled one (``model.predict(x,
    deterministic=False)``, which :class:`agents.policies.sb3_models.SB3Agent` calls directly)
    is drawn for the batch as given, one noise per row, and compiled for each size it meets.
    """
    x = np.asarray(x)
    n = x.shape[0]
    size = bucket_size(n)
    padded = x
    if size != n:
        padded = np.zeros((size, *x.shape[1:]), dtype=x.dtype)
        padded[:n] = x
    action, _ = model.predict(padded, deterministic=True)
    return np.asarray(action)[:n]
