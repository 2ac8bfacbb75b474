"""The variant files of ``agents/hyperparams/variants/``: each is a valid set of overrides of
its algorithm's entry (what ``pendubot sweep --config ALGO=FILE`` would run), every value
names its source, and each changes what its comments say it changes and nothing else."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.algos import ALGORITHMS
from agents.rl.config import load_hyperparams, read_config
from agents.zoo import read_hyperparams_file

VARIANTS = Path(__file__).resolve().parents[1] / "agents" / "hyperparams" / "variants"
FILES = sorted(VARIANTS.glob("*.yml"))


def _algo(path: Path) -> str:
    """The algorithm a variant file is for: the longest registered name its stem starts with
    followed by ``_`` (``sbx_td3_norm.yml`` is sbx_td3's, not sbx's)."""
    names = [a for a in ALGORITHMS if path.stem.startswith(a + "_")]
    assert names, f"{path.name} names no registered algorithm"
    return max(names, key=len)


def test_there_are_variant_files():
    assert {
        "ppo_dr.yml", "ppo_narrow.yml", "ppo_big.yml", "ppo_lowstd.yml", "sbx_td3_norm.yml",
        "sbx_td3_gamma99.yml",
    } <= {f.name for f in FILES}  # fmt: skip


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_a_variant_overrides_its_algorithms_entry_with_sourced_values(path):
    algo = _algo(path)
    overrides = read_config(path)
    assert overrides, "a variant with no override"
    _, sources = load_hyperparams(algo, overrides)
    for key in overrides:
        assert sources[key] == "--config"
    # each value line carries its source, as the entries' files do
    values, comments = read_hyperparams_file(path)["PendubotTrack-v2"]
    assert set(comments) == set(values)
    for key, comment in comments.items():
        assert comment and ("ours" in comment or "Zoo" in comment), (path.name, key)


def test_the_precision_variants_change_one_thing_each():
    base, _ = load_hyperparams("ppo")

    def changed(name):
        hp, _ = load_hyperparams("ppo", read_config(VARIANTS / name))
        return {k for k in set(hp) | set(base) if hp.get(k) != base.get(k)}, hp

    keys, narrow = changed("ppo_narrow.yml")
    assert keys == {"env_kwargs"}
    assert narrow["env_kwargs"] == {**base["env_kwargs"], "tracking_scale": 0.03}
    keys, big = changed("ppo_big.yml")
    pk = {k: v for k, v in big["policy_kwargs"].items() if k != "net_arch"}
    assert keys == {"policy_kwargs"} and pk == {
        k: v for k, v in base["policy_kwargs"].items() if k != "net_arch"
    }
    assert big["policy_kwargs"]["net_arch"] == {"pi": [256, 256], "vf": [256, 256]}
    keys, sliding = changed("ppo_sliding.yml")
    assert keys == {"env_wrapper"}
    assert sliding["env_wrapper"] == "agents.policies.sliding_obs.SlidingVariableObservation"
    keys, law = changed("ppo_law.yml")
    assert keys == {"env_wrapper"}
    assert law["env_wrapper"] == "agents.policies.law_obs.SuperTwistingTermsObservation"
    keys, low = changed("ppo_lowstd.yml")
    assert keys == {"policy_kwargs"} and low["policy_kwargs"] == {
        **base["policy_kwargs"],
        "log_std_init": -2.0,
    }


def _changed(algo, name):
    """The keys (and new values) where a variant's hyperparameters differ from the entry's."""
    base, _ = load_hyperparams(algo)
    hp, _ = load_hyperparams(algo, read_config(VARIANTS / name))
    return {k: hp.get(k) for k in set(hp) | set(base) if hp.get(k) != base.get(k)}


def test_the_off_policy_variants_change_one_thing_each():
    for algo in ("sbx_td3", "sbx_sac", "sbx_tqc", "sbx_crossq"):
        base, _ = load_hyperparams(algo)
        assert base["normalize"] is False and base["gamma"] == 0.98  # what the variants change
        norm = {"normalize": {"norm_obs": True, "norm_reward": False}}
        assert _changed(algo, f"{algo}_norm.yml") == norm
    assert _changed("sbx_td3", "sbx_td3_gamma99.yml") == {"gamma": 0.99}
    # the sliding feature on normalised SAC: sbx_sac_norm.yml's change and the one key more
    assert _changed("sbx_sac", "sbx_sac_norm_sliding.yml") == {
        **_changed("sbx_sac", "sbx_sac_norm.yml"),
        "env_wrapper": "agents.policies.sliding_obs.SlidingVariableObservation",
    }
    # PPO's randomisation with the feature designed for each episode's alpha: one key more
    dr = _changed("ppo", "ppo_dr.yml")
    sliding = {"agents.policies.sliding_obs.SlidingVariableObservation": {"episode_alpha": True}}
    assert _changed("ppo", "ppo_dr_sliding.yml") == {**dr, "env_wrapper": [sliding]}
    # the same feature on normalised CrossQ: its _norm change and the one key more
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm.yml"),
        "env_wrapper": "agents.policies.sliding_obs.SlidingVariableObservation",
    }
    # and with the learning rate decayed linearly to 0 (one key more)
    assert _changed("sbx_sac", "sbx_sac_norm_sliding_lin.yml") == {
        **_changed("sbx_sac", "sbx_sac_norm_sliding.yml"),
        "learning_rate": "lin_0.00073",
    }
    # CrossQ-sliding with its target entropy annealed late (one key more)
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_ent.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm_sliding.yml"),
        "entropy_anneal": {"start": 0.5, "from_target_entropy": -1.0,
                           "final_target_entropy": -5.0},
    }  # fmt: skip
    # CrossQ-sliding with the error integral after the feature (the wrapper key alone)
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm_sliding.yml"),
        "env_wrapper": [
            "agents.policies.sliding_obs.SlidingVariableObservation",
            "agents.policies.integral_obs.ErrorIntegralObservation",
        ],
    }
    # CrossQ-sliding-int with one more change each: wider networks, a longer horizon, the
    # integral without a leak (the wrapper's keyword alone), three times the budget and a
    # narrower tracking kernel
    integral = _changed("sbx_crossq", "sbx_crossq_norm_sliding_int.yml")
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_wide.yml") == {
        **integral,
        "policy_kwargs": {"net_arch": [256, 256]},
    }
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_g99.yml") == {
        **integral,
        "gamma": 0.99,
    }
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_noleak.yml") == {
        **integral,
        "env_wrapper": [
            "agents.policies.sliding_obs.SlidingVariableObservation",
            {"agents.policies.integral_obs.ErrorIntegralObservation": {"leak_time": None}},
        ],
    }
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_3m.yml") == {
        **integral,
        "n_timesteps": 3_000_000,
    }
    base, _ = load_hyperparams("sbx_crossq")
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow.yml") == {
        **integral,
        "env_kwargs": {**base["env_kwargs"], "tracking_scale": 0.03},
    }
    # the narrower kernel with the actor's weights averaged over the last quarter
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow.yml"),
        "weight_average": {"start": 0.75, "every": 1000},
    }
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa50.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow.yml"),
        "weight_average": {"start": 0.5, "every": 1000},
    }
    # the second half's average with the normalisation frozen over it
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa50_frozen.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow.yml"),
        "weight_average": {"start": 0.5, "every": 1000, "freeze_normalization": True},
    }
    # the narrow kernel narrowed to the sharp one over the last 0.6M env-steps
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa_curriculum.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa.yml"),
        "tolerance_curriculum": {
            "start": 0.4,
            "from_tracking_scale": 0.03,
            "final_tracking_scale": 0.01,
        },
    }
    # a kernel a third as wide again, averaged as the narrow arm is
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_sharp_swa.yml") == {
        **integral,
        "env_kwargs": {**base["env_kwargs"], "tracking_scale": 0.01},
        "weight_average": {"start": 0.75, "every": 1000},
    }
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_swa.yml") == {
        **integral,
        "weight_average": {"start": 0.75, "every": 1000},
    }
    # and with PPO's domain randomisation (the same ranges, one more key)
    dr = _changed("ppo", "ppo_dr.yml")
    assert _changed("sbx_sac", "sbx_sac_norm_sliding_dr.yml") == {
        **_changed("sbx_sac", "sbx_sac_norm_sliding.yml"),
        **dr,
    }
    # the averaged narrow CrossQ under the same randomisation, its feature the episode's
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa_dr.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa.yml"),
        **dr,
        "env_wrapper": [sliding, "agents.policies.integral_obs.ErrorIntegralObservation"],
    }
    # ... with a lower constant learning rate
    assert _changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa_dr_lr3e4.yml") == {
        **_changed("sbx_crossq", "sbx_crossq_norm_sliding_int_narrow_swa_dr.yml"),
        "learning_rate": 0.0003,
    }
