"""The API reference's env page (``docs/api``): the Gymnasium-style docstring of
``PendubotTrackEnv`` becomes reStructuredText sections and tables. The build itself,
``sphinx-build -W --keep-going -b html docs/api OUT``, runs in ``.ci/run``."""

from __future__ import annotations

import inspect
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "api" / "_ext"))
from pendubot_sphinx import markdown_to_rst

from pendubot_env.env import PendubotTrackEnv


def test_the_env_docstring_has_its_sections_and_tables_as_rst():
    doc = inspect.getdoc(PendubotTrackEnv)
    assert doc is not None
    rst = markdown_to_rst(doc)
    titles = [rst[i - 1] for i, line in enumerate(rst) if line and set(line) == {"-"}]
    assert titles == [
        "Description", "Action Space", "Observation Space", "Rewards", "Starting State",
        "Episode End", "Info", "Arguments", "Version History",
    ]  # fmt: skip
    tables = [i for i, line in enumerate(rst) if line.strip() == ".. list-table::"]
    assert len(tables) == 4  # action, observation, reward terms, arguments
    assert not [line for line in rst if line.lstrip().startswith("|")]  # no pipe table left
    # a unit "-" is text, not a bullet list
    assert "     - \\-" in rst


def test_a_ragged_table_is_an_error_not_a_silent_misrendering():
    with pytest.raises(ValueError, match="cells"):
        markdown_to_rst("| a | b |\n|---|---|\n| 1 |\n")
