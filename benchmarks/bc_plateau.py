"""Why does behaviour cloning plateau near 5e-3 rad? Controlled ablations of the clone.

``pendubot train --bc`` clones the super-twisting expert with a 64x64 tanh MLP of the
observation on 32 000 expert transitions (``agents/hyperparams/bc.yml``), and its clones track
at 5e-3 to 8e-3 rad median RMS on suite v1's nominal episodes, 25-40x the expert. Three
explanations are candidates, and each arm below changes one thing against the first:

* **capacity**: a 256x256 network;
* **data**: 8x the transitions (128 envs instead of 16), or the same count with 3x the
  executed-action noise (DART's coverage of states off the expert's path);
* **the expert's state**: the expert's action depends on its super-twisting integral ``u1``,
  which the observation does not hold. The *oracle* arm gives the network ``u1 / tau_max``
  as an input, read from a copy of the expert that runs alongside the clone (as the
  residual agent's expert does) and sees the same observations: the law's integral along the
  clone's own run, a filter of the observations, so a clone with it is a policy whose state is
  that integrator; but it runs the expert's law to compute it.
* **the law's shape**: the super-twisting torque is ``-M1 |sigma|^(1/2) sign(sigma) + u1``
  (eq. 20), with the sliding variable ``sigma`` a function of the observation. Its first
  term is continuous but not Lipschitz at the sliding surface ``sigma = 0``, where the
  tracking happens: its gain ``M1 / (2 |sigma|^(1/2))`` grows without bound, and a smooth
  network can only approximate it with a finite one. The *feature* arms give the network
  ``|sigma|^(1/2) sign(sigma)`` (from the expert's surface) as an input: a function of the
  observation alone, so it adds no information, only the shape.

Every arm fits the same way (MSE on the expert's clean action, Adam at 1e-3 with cosine decay
to 0, batches of 256, 30 epochs, inputs standardised by the data's mean and deviation, as
``VecNormalize`` is set from the expert data), on data collected exactly as
:func:`agents.rl.imitation.collect_transitions` collects it for ``pendubot train --bc``. The
scores of each fit:

* **fit error**: the action RMSE in N m on fresh expert data (another seed), i.e. how well the
  network imitates the expert where the expert goes;
* **closed-loop error**: the same RMSE along the clone's own closed loop over [10, 20] s of
  the nominal episodes (the expert alongside labels every step), i.e. the error where the
  clone goes;
* the nominal episodes' median RMS tracking error over [10, 20] s and their success rate
  (suite v1's 17 nominal starts, 20 s at dt = 0.01: the scores of ``pendubot compare``).

``--study dagger`` asks whether the best arm's remaining gap closes with the clone's own
states: one DAgger round (Ross et al., 2011; the clone acts, with the same executed-action
noise, the expert labels, and the clone is fitted again from scratch on all the data) against
its control, the same count of transitions from the expert alone. Both are scored on the
suite's reference and plant episodes as well, with the clone's expert (its integral and its
feature) designed for each batch's ``alpha``, as ``pendubot compare`` designs the expert.

Run ``python -m benchmarks.bc_plateau`` (about 15 min on one core; ``--study dagger`` about 50
min); it prints a Markdown table
(IQM over the seeds with a 95 % bootstrap interval) and, with ``--json FILE``, writes the
per-seed numbers.
docs/rl.md, "Precision: what limits pure-RL tracking error", reads the table.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from numpy.typing import NDArray

from agents.evaluation.batch_rollout import rollout_batches, start_batch
from agents.evaluation.metrics import MetricsConfig, compute_metrics
from agents.evaluation.suite import Condition, Suite, default_suite
from agents.policies.sliding_obs import sliding_feature
from agents.rl.config import load_bc_config
from agents.rl.imitation import collect_transitions, make_bc_expert
from benchmarks.ppo_variants import iqm, iqm_ci
from benchmarks.provenance import provenance, write_results
from pendubot_env.config import V2_REWARD
from pendubot_env.params import ExosystemParams, PendubotParams

#: The training env of ``pendubot train --algo ppo --bc`` on PendubotTrack-v2 (10-s episodes).
ENV_KWARGS = {**V2_REWARD, "episode_duration": 10.0}
DT, TAU_MAX = 0.01, PendubotParams().tau_max


@dataclass(frozen=True)
class Arm:
    """One set-up of the clone: network width, data (envs and executed-action noise) and
    the inputs beyond the observation (``"u1"``: the expert's integral; ``"sigma"``: the
    feature ``|sigma|^(1/2) sign(sigma)`` of the expert's sliding variable)."""

    name: str
    hidden: tuple[int, ...] = (64, 64)
    n_envs: int = 16
    action_noise: float = 0.1
    inputs: tuple[str, ...] = ()
    dagger_rounds: int = 0
    robust: bool = False  # also scored on the suite's reference and plant episodes


BASE = Arm("BC as `pendubot train --bc` (64x64, 32k transitions, noise 0.1)")
ARMS = (
    BASE,
    replace(BASE, name="capacity: 256x256", hidden=(256, 256)),
    replace(BASE, name="data: 8x the transitions (256k)", n_envs=128),
    replace(BASE, name="coverage: executed-action noise 0.3", action_noise=0.3),
    replace(BASE, name="oracle: the expert's integral u1 as an input", inputs=("u1",)),
    replace(BASE, name="feature: |sigma|^(1/2) sign(sigma) as an input", inputs=("sigma",)),
    replace(BASE, name="both: u1 and the sigma feature", inputs=("u1", "sigma")),
    replace(
        BASE,
        name="both, 256x256, 8x the transitions",
        inputs=("u1", "sigma"),
        hidden=(256, 256),
        n_envs=128,
    ),
)
#: ``--study dagger``: does the best arm's remaining gap close with the clone's own states?
#: One DAgger round against its control, the same count of transitions from the expert alone;
#: both scored on the whole suite, so that a gain in precision shows its cost in robustness.
BEST = ARMS[-1]
DAGGER_ARMS = (
    replace(BEST, name="both, 256x256, 16x the transitions (512k)", n_envs=256, robust=True),
    replace(
        BEST,
        name="both, 256x256, 8x the transitions, then one DAgger round (512k)",
        dagger_rounds=1,
        robust=True,
    ),
)
STUDIES = {"ablations": ARMS, "dagger": DAGGER_ARMS}


class _Recorder:
    """The expert behind SB3's ``predict``, recording the integral ``u1`` each call starts
    from (after an episode start's reset to 0): the state the label depends on."""

    def __init__(self, expert: Any) -> None:
        self.expert = expert
        self.u1: list[NDArray[np.float64]] = []

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:  # fmt: skip
        self.u1.append(_u1_in(state, episode_start, len(obs)))
        return self.expert.predict(obs, state=state, episode_start=episode_start)


def _u1_in(state: Any, episode_start: Any, n: int) -> NDArray[np.float64]:
    u1 = np.zeros(n) if state is None else np.asarray(state, np.float64).reshape(n).copy()
    if episode_start is not None:
        u1[np.asarray(episode_start, bool).reshape(n)] = 0.0
    return u1


class _Learner:
    """A clone acting in a DAgger round (``collect_transitions``' ``learner``): its integral
    input is the one the labelling expert has just recorded for this step, i.e. the law's
    integral along the clone's own run."""

    def __init__(self, clone: Clone, rec: _Recorder, inputs: tuple[str, ...]) -> None:
        self.clone, self.rec, self.inputs = clone, rec, inputs

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:  # fmt: skip
        x = features(obs, self.rec.u1[-1], self.inputs, self.rec.expert)
        return np.clip(self.clone.act(x), -1, 1), state


def collect(arm: Arm, seed: int, clone: Clone | None = None
            ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:  # fmt: skip
    """Inputs ``(M, 6 to 8)`` and expert labels ``(M, 1)`` of one arm's data, collected as
    ``pendubot train --bc`` collects (bc.yml's steps per env); with ``clone``, the clone
    acts and the expert labels (a DAgger round)."""
    cfg = load_bc_config()
    rec = _Recorder(make_bc_expert(cfg, dt=DT, tau_max=TAU_MAX))
    learner = None if clone is None else _Learner(clone, rec, arm.inputs)
    data = collect_transitions(rec, n_envs=arm.n_envs, steps_per_env=cfg.steps_per_env,
                               seed=seed, env_kwargs=ENV_KWARGS,
                               action_noise=arm.action_noise, learner=learner)  # fmt: skip
    u1 = np.swapaxes(np.stack(rec.u1), 0, 1).reshape(-1)  # env-major, as the data
    return features(data.obs, u1, arm.inputs, rec.expert), data.labels


def features(obs: Any, u1: NDArray[np.float64], inputs: tuple[str, ...],
             expert: Any) -> NDArray[np.float32]:  # fmt: skip
    """The network's input: the observation, then the arm's extra inputs (``u1 / tau_max``,
    ``|sigma|^(1/2) sign(sigma)`` with ``sigma`` from the expert's surface)."""
    o = np.asarray(obs, np.float64)
    cols = [o]
    if "u1" in inputs:
        cols.append((u1 / TAU_MAX)[:, None])
    if "sigma" in inputs:
        cols.append(sliding_feature(o, expert.surface)[:, None])
    return np.concatenate(cols, axis=1).astype(np.float32)


class Clone(th.nn.Module):
    """A tanh MLP of standardised inputs (PPO's policy network and linear mean head)."""

    def __init__(self, x: NDArray[np.float32], hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.mean, self.std = th.as_tensor(x.mean(0)), th.as_tensor(x.std(0) + 1e-8)
        layers: list[th.nn.Module] = []
        width = x.shape[1]
        for h in hidden:
            layers += [th.nn.Linear(width, h), th.nn.Tanh()]
            width = h
        self.net = th.nn.Sequential(*layers, th.nn.Linear(width, 1))

    def forward(self, x: th.Tensor) -> th.Tensor:
        return self.net((x - self.mean) / self.std)

    def act(self, x: NDArray[Any]) -> NDArray[np.float32]:
        with th.no_grad():
            return self(th.as_tensor(np.asarray(x, np.float32))).numpy()


def fit(x: NDArray[np.float32], y: NDArray[np.float32], arm: Arm, seed: int) -> Clone:
    """bc.yml's regression: MSE, Adam, cosine decay to 0, its epochs and batch size."""
    cfg = load_bc_config()
    th.manual_seed(seed)
    clone = Clone(x, arm.hidden)
    opt = th.optim.Adam(clone.parameters(), lr=cfg.learning_rate)
    m = len(x)
    total = cfg.epochs * math.ceil(m / cfg.batch_size)
    sched = th.optim.lr_scheduler.CosineAnnealingLR(opt, total)
    xt, yt = th.as_tensor(x), th.as_tensor(y)
    rng = np.random.default_rng(seed)
    for _ in range(cfg.epochs):
        perm = rng.permutation(m)
        for lo in range(0, m, cfg.batch_size):
            idx = th.as_tensor(perm[lo : lo + cfg.batch_size])
            loss = th.mean((clone(xt[idx]) - yt[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    return clone


class ClonePolicy:
    """The clone behind SB3's ``predict``, with the expert alongside: it labels every step
    (the closed-loop error) and, for an oracle arm, gives its integral as the input. The
    expert, and so the integral and the sigma feature, is designed for ``alpha`` (rad/s),
    as the regulators are told a condition's."""

    def __init__(self, clone: Clone, inputs: tuple[str, ...], window_from: int,
                 alpha: float = 0.3) -> None:  # fmt: skip
        self.clone, self.inputs, self.window_from = clone, inputs, window_from
        self.expert = make_bc_expert(load_bc_config(), dt=DT, tau_max=TAU_MAX, alpha=alpha)
        self.k = self.window_steps = 0
        self.sq: NDArray[np.float64] | None = None  # per row, over the metrics window

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:  # fmt: skip
        n = len(obs)
        u1 = _u1_in(state, episode_start, n)
        label, state = self.expert.predict(obs, state=state, episode_start=episode_start)
        action = np.clip(self.clone.act(features(obs, u1, self.inputs, self.expert)), -1, 1)
        if self.sq is None:
            self.sq = np.zeros(n)
        if self.k >= self.window_from:
            self.sq += ((action - np.asarray(label).reshape(n, 1)) * TAU_MAX)[:, 0] ** 2
            self.window_steps += 1
        self.k += 1
        return action, state

    def closed_loop_rmse(self, up: list[bool]) -> float:
        """The label error over the metrics window, N m, of the episodes that stayed up (a
        fallen row's is meaningless); NaN if none did."""
        if self.sq is None or not any(up):
            return math.nan
        return math.sqrt(float(np.mean(self.sq[up])) / self.window_steps)


def _metrics(policy: Any, conds: list[Condition], suite: Suite) -> list[dict[str, Any]]:
    """One batch of conditions of one plant and frequency: each episode's metrics."""
    exo = ExosystemParams(alpha=conds[0].alpha, amplitude=float(np.hypot(*conds[0].w0)))
    batch = start_batch([c.x0 for c in conds], [c.w0 for c in conds], duration=suite.duration,
                        dt=suite.dt, params=conds[0].plant, exo=exo)  # fmt: skip
    out = rollout_batches(policy, [batch])
    return [compute_metrics(out.trajectory(r), MetricsConfig()) for r in range(len(conds))]


def _summary(metrics: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "rms_median": statistics.median(m["rms_error"] for m in metrics),
        "success": sum(m["success"] for m in metrics) / len(metrics),
        "terminated": sum(bool(m["terminated"]) for m in metrics),
    }


def nominal_scores(policy: Any) -> tuple[dict[str, Any], list[bool]]:
    """The 17 nominal episodes of suite v1 in one batch: the median RMS error over the
    metrics window, the success rate and the terminations; and which episodes stayed up."""
    suite = default_suite()
    metrics = _metrics(policy, [c for c in suite.conditions if c.category == "nominal"], suite)
    return _summary(metrics), [not m["terminated"] for m in metrics]


def robust_scores(policy_for: Callable[[float], Any]) -> dict[str, Any]:
    """Suite v1's reference and plant episodes, one batch per plant and frequency, each run by
    ``policy_for(alpha)`` (a fresh policy designed for, or told, the batch's frequency, as
    ``pendubot compare`` tells the regulators): ``{category}_{score}`` per category."""
    suite = default_suite()
    groups: dict[tuple[Any, float], list[Condition]] = {}
    for c in suite.conditions:
        if c.category in ("reference", "plant"):
            groups.setdefault((c.plant, c.alpha), []).append(c)
    per: dict[str, list[dict[str, Any]]] = {"reference": [], "plant": []}
    for (_, alpha), conds in groups.items():
        metrics = _metrics(policy_for(alpha), conds, suite)
        for c, m in zip(conds, metrics, strict=True):
            per[c.category].append(m)
    return {f"{cat}_{k}": v for cat, ms in per.items() for k, v in _summary(ms).items()}


def run_arm(arm: Arm, seed: int) -> dict[str, Any]:
    """Collect, fit and score one arm on one seed."""
    t0 = time.perf_counter()
    x, y = collect(arm, seed)
    clone = fit(x, y, arm, seed)
    for r in range(1, arm.dagger_rounds + 1):  # Ross et al. (2011), beta = 0: refit on all
        xr, yr = collect(arm, seed + 2000 * r, clone)
        x, y = np.concatenate([x, xr]), np.concatenate([y, yr])
        clone = fit(x, y, arm, seed)
    xh, yh = collect(replace(arm, n_envs=16), seed + 1000)  # fresh expert data, 32k
    fit_rmse = float(np.sqrt(np.mean((np.clip(clone.act(xh), -1, 1) - yh) ** 2)) * TAU_MAX)
    window = round(MetricsConfig().window_start / DT)
    policy = ClonePolicy(clone, arm.inputs, window)
    scores, up = nominal_scores(policy)
    if arm.robust:
        scores.update(robust_scores(lambda alpha: ClonePolicy(clone, arm.inputs, window, alpha)))
    return {"arm": arm.name, "seed": seed, "transitions": len(x), "fit_rmse_nm": fit_rmse,
            **scores, "closed_loop_rmse_nm": policy.closed_loop_rmse(up),
            "seconds": round(time.perf_counter() - t0, 1)}  # fmt: skip


def expert_scores() -> dict[str, Any]:
    """The expert itself on the same episodes (its own label: closed-loop error 0), designed
    for each batch's frequency on the reference episodes."""

    def expert(alpha: float = 0.3) -> Any:
        return make_bc_expert(load_bc_config(), dt=DT, tau_max=TAU_MAX, alpha=alpha)

    return {**nominal_scores(expert())[0], **robust_scores(expert)}


def table(rows: list[dict[str, Any]], expert: dict[str, Any]) -> list[str]:
    """The Markdown table: per arm, IQM over seeds [95 % bootstrap CI]."""

    def cell(values: list[float], fmt: str) -> str:
        lo, hi = iqm_ci(values)
        return f"{iqm(values):{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"

    robust = any("reference_success" in r for r in rows)
    extra = " reference success | plant success |" if robust else ""
    lines = [
        "| arm | seeds | fit error, N m | closed-loop error, N m | nominal median RMS, rad "
        "| nominal success |" + extra,
        "|---|---|---|---|---|---|" + ("---|---|" if robust else ""),
    ]
    keys = ("reference_success", "plant_success") if robust else ()
    for arm in dict.fromkeys(r["arm"] for r in rows):
        rs = [r for r in rows if r["arm"] == arm]
        name = arm.replace("|", "\\|")  # a cell's pipe, escaped (GitHub Markdown)
        lines.append(
            f"| {name} | {len(rs)} | {cell([r['fit_rmse_nm'] for r in rs], '.3f')} "
            f"| {cell([r['closed_loop_rmse_nm'] for r in rs], '.3f')} "
            f"| {cell([r['rms_median'] for r in rs], '.2e')} "
            f"| {cell([r['success'] for r in rs], '.2f')} |"
            + "".join(f" {cell([r[k] for r in rs], '.2f')} |" for k in keys)
        )
    lines.append(f"| the expert itself | - | 0 | 0 | {expert['rms_median']:.2e} "
                 f"| {expert['success']:.2f} |"
                 + "".join(f" {expert[k]:.2f} |" for k in keys))  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bc_plateau", description=__doc__
                                 .splitlines()[0])  # fmt: skip
    ap.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated seeds (default 0-4)")
    ap.add_argument("--study", choices=sorted(STUDIES), default="ablations",
                    help="the ablations of the plateau (default), or a DAgger round on the "
                    "best arm against its control")  # fmt: skip
    ap.add_argument("--json", type=Path, help="write the per-seed numbers here")
    args = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
        if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
            raise ValueError
    except ValueError:
        ap.error(f"--seeds must be distinct integers >= 0, got {args.seeds!r}")
    prov = provenance(" ".join(["python -m benchmarks.bc_plateau", *(argv or sys.argv[1:])]))
    th.set_num_threads(1)
    rows = []
    for arm in STUDIES[args.study]:
        for seed in seeds:
            rows.append(run_arm(arm, seed))
            print(f"# {arm.name}, seed {seed}: {rows[-1]}", file=sys.stderr, flush=True)
    expert = expert_scores()
    print(f"{len(seeds)} seeds per arm, IQM [95 % bootstrap CI over the seeds]; suite v1's 17 "
          "nominal episodes.")  # fmt: skip
    print()
    print("\n".join(table(rows, expert)))
    if args.json is not None:
        write_results(args.json, {"provenance": prov, "seeds": seeds, "rows": rows,
                                  "expert": expert})  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
