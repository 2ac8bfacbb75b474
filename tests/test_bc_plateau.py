"""The clone ablations of ``benchmarks/bc_plateau.py``: its extra inputs are what the expert's
law is made of, its data are ``pendubot train --bc``'s, and its scores are those of the suite."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import bc_plateau as bp
from controllers.policy import SuperTwistingExpert
from pendubot_env.params import PendubotParams


def _explicit_expert(alpha: float = 0.3) -> SuperTwistingExpert:
    return SuperTwistingExpert(PendubotParams(), alpha=alpha, discretisation="explicit",
                               dt=bp.DT, tau_max=bp.TAU_MAX)  # fmt: skip


def test_the_recorded_integral_and_the_sigma_feature_make_the_explicit_law_exactly():
    """With the explicit law ``tau = sat(-M1 |sigma|^(1/2) sign(sigma) + u1)`` (eq. 20) the
    two extra inputs must give the expert's label by that formula. Tolerance 1e-4 of
    tau_max: the compiled kernel evaluates sigma in its own order of operations, and the
    square root amplifies that near the surface (2e-6 seen); an integral off by one step is
    off by M2 dt / tau_max = 3.75e-3, and a wrong feature by O(0.1), so the test fails if the
    integral recorded is a step late or not reset at an episode start, or the feature is not
    the law's."""
    expert = _explicit_expert()
    rec = bp._Recorder(expert)
    data = bp.collect_transitions(rec, n_envs=4, steps_per_env=300, seed=3,
                                  env_kwargs={**bp.ENV_KWARGS, "episode_duration": 1.0},
                                  action_noise=0.1)  # fmt: skip
    u1 = np.swapaxes(np.stack(rec.u1), 0, 1).reshape(-1)
    x = bp.features(data.obs, u1, ("u1", "sigma"), expert)
    assert x.shape == (len(data), 8)
    m1 = expert.st_gains.M1
    tau = np.clip(-m1 * x[:, 7].astype(np.float64) + x[:, 6] * bp.TAU_MAX, -bp.TAU_MAX, bp.TAU_MAX)
    np.testing.assert_allclose(tau / bp.TAU_MAX, data.labels[:, 0], atol=1e-4)
    assert np.abs(u1).max() > 0.05  # the integral moved: the check is not of zeros
    # every episode start (300 steps, 1-s episodes: 3 per env) starts from u1 = 0
    starts = np.flatnonzero(np.concatenate([[True], data.dones[:-1]]))
    assert len(starts) >= 4 * 2 and np.all(u1[starts] == 0.0)


def test_the_clone_policy_with_a_perfect_network_scores_as_the_expert():
    """A "clone" that returns the expert's own law from the two features (explicit law) must
    score exactly as the expert on the nominal episodes, with closed-loop error 0: the
    scoring path adds nothing of its own."""
    import torch as th

    expert = _explicit_expert()

    class Law(th.nn.Module):
        def act(self, x):
            x = np.asarray(x, np.float64)
            tau = -expert.st_gains.M1 * x[:, 7] + x[:, 6] * bp.TAU_MAX
            return np.clip(tau / bp.TAU_MAX, -1, 1).astype(np.float32)[:, None]

    policy = bp.ClonePolicy(Law(), ("u1", "sigma"), window_from=1000)
    policy.expert = expert
    clone, up = bp.nominal_scores(policy)
    alone, _ = bp.nominal_scores(expert)
    assert policy.closed_loop_rmse(up) == pytest.approx(0.0, abs=1e-5)
    assert clone["rms_median"] == pytest.approx(alone["rms_median"], rel=1e-3)
    assert (clone["success"], clone["terminated"]) == (alone["success"], alone["terminated"])


def test_the_robust_scores_give_each_batch_its_frequency():
    """The same perfect "clone" on the suite's reference and plant episodes, its expert (its
    integral and its feature) built for each batch's alpha, must score exactly as the expert
    designed for it; one built for 0.3 everywhere (what a clone without its condition's
    alpha would see) must not, on the reference episodes at 0.15 and 0.6 rad/s."""
    import torch as th

    m1 = _explicit_expert().st_gains.M1

    class Law(th.nn.Module):
        def act(self, x):
            x = np.asarray(x, np.float64)
            return np.clip((-m1 * x[:, 7] + x[:, 6] * bp.TAU_MAX) / bp.TAU_MAX, -1, 1)[:, None]

    def clone(alpha, design=None):
        policy = bp.ClonePolicy(Law(), ("u1", "sigma"), window_from=1000, alpha=alpha)
        # its own expert (bc.yml's, implicit) is designed for the batch's alpha: its manifold too
        assert policy.expert.alpha == alpha and policy.expert.manifold.alpha == alpha
        policy.expert = _explicit_expert(alpha if design is None else design)
        return policy

    told = bp.robust_scores(clone)
    alone = bp.robust_scores(_explicit_expert)
    for k in ("reference_success", "plant_success", "reference_terminated", "plant_terminated"):
        assert told[k] == alone[k], k
    for k in ("reference_rms_median", "plant_rms_median"):
        assert told[k] == pytest.approx(alone[k], rel=1e-3), k
    # half the 32 reference episodes (the amplitude ones) run at 0.3 either way, so the
    # median is diluted: 1.56x measured for this deterministic run, 1.3x asserted
    untold = bp.robust_scores(lambda alpha: clone(alpha, design=0.3))
    assert untold["reference_rms_median"] > 1.3 * told["reference_rms_median"]


def test_bad_seeds_are_a_usage_error(capsys):
    for bad in ("", "a", "-1", "1,1"):
        with pytest.raises(SystemExit) as exc:
            bp.main(["--seeds", bad])
        assert exc.value.code == 2
    assert "--seeds must be distinct integers >= 0" in capsys.readouterr().err
