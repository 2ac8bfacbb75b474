"""The policy registry (agents.policies.registry): names, construction, errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from agents.policies.registry import (
    POLICY_NAMES,
    available_policies,
    describe_policy,
    make_policy,
    policy_label,
)
from controllers.baselines import NonlinearRegulator
from controllers.policy import SuperTwistingExpert
from pendubot_env.params import PendubotParams

OBS = np.array([[1.3, 0.2, 0.0, 0.0, 0.0, 1.0], [1.5, -0.1, 0.2, 0.0, 0.6, 0.8]], np.float32)


@pytest.mark.parametrize("name", POLICY_NAMES)
def test_every_controller_builds_and_predicts(name: str) -> None:
    pol = make_policy(name, dt=0.01, tau_max=4.0)
    action, _ = pol.predict(OBS, state=None, episode_start=np.ones(2, bool), deterministic=True)
    action = np.asarray(action)
    assert action.shape == (2, 1)
    assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
    assert describe_policy(name)
    assert policy_label(name) == name


def test_expert_variants_are_what_the_table_says() -> None:
    e = make_policy("expert", dt=0.005)
    assert isinstance(e, SuperTwistingExpert)
    assert (e.manifold.name, e.discretisation, e.law, e.dt) == (
        "computed",
        "implicit",
        "super_twisting",
        0.005,
    )
    p = make_policy("expert-paper")
    assert isinstance(p, SuperTwistingExpert)
    assert (p.manifold.name, p.discretisation) == ("paper", "explicit")
    s = make_policy("first-order-smc")
    assert isinstance(s, SuperTwistingExpert) and s.law == "first_order"


def test_controllers_keep_the_nominal_model_they_are_given() -> None:
    nominal = PendubotParams().scaled(m2=1.1)
    pol = make_policy("nonlinear-regulator", params=nominal, alpha=0.6)
    assert isinstance(pol, NonlinearRegulator)
    assert pol.params == nominal and pol.alpha == 0.6


def test_available_lists_controllers_first() -> None:
    names = available_policies(include_shipped=False)
    assert tuple(names) == POLICY_NAMES
    for extra in available_policies()[len(POLICY_NAMES) :]:
        assert extra.startswith("shipped:")


def test_labels_of_model_files() -> None:
    assert policy_label("sac:runs/sac-seed0/model.zip") == "sac (sac-seed0)"
    assert policy_label("shipped:ppo") == "ppo (shipped)"


@pytest.mark.parametrize(
    "name", ["", "Expert", "dqn:model.zip", "ppo:", "shipped:", "expert:extra"]
)
def test_unknown_names_are_value_errors(name: str) -> None:
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy(name)


def test_bad_arguments() -> None:
    with pytest.raises(TypeError, match="policy name"):
        make_policy(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dt"):
        make_policy("expert", dt=0.0)
    with pytest.raises(ValueError, match="alpha"):
        make_policy("expert", alpha=float("nan"))
    with pytest.raises(ValueError, match="tau_max"):
        make_policy("zero", tau_max=-1.0)
    with pytest.raises(TypeError, match="params"):
        make_policy("expert", params={"m1": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="shipped agent"):
        make_policy("shipped:no-such-agent")


def test_missing_model_file_is_a_clear_error(tmp_path: object) -> None:
    with pytest.raises((FileNotFoundError, ValueError), match="model"):
        make_policy(f"ppo:{tmp_path}/missing/model.zip")


@pytest.mark.slow
def test_a_shipped_agent_without_the_rl_extra_names_the_extra() -> None:
    """Without stable-baselines3 the command says which extra to install, in one line with
    exit 2, instead of "shipped agents: none" (``sys.modules[name] = None`` makes an import
    of ``name`` fail as if it were not installed)."""
    code = (
        "import sys\n"
        "sys.modules['stable_baselines3'] = None\n"
        "from agents.cli import main\n"
        "sys.exit(main(['evaluate', '--policy', 'shipped:ppo', '--episodes', '1']))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'pendubot[rl]'" in lines[0], res.stderr
    assert "Traceback" not in res.stderr
