"""Sphinx configuration of the API reference (``sphinx-build -W --keep-going -b html docs/api
OUT``; ``.ci/run`` builds it so that a broken docstring or cross-reference fails CI).

numpydoc reads the docstrings; every cross-reference must resolve (``nitpicky``), except those
into the libraries the package builds on (numpy, Gymnasium, stable-baselines3, torch, ...),
which are not documented here and would need the network to link (no intersphinx).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))  # the package, from this checkout
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

project = "pendubot"
author = "pendubot developers"
copyright = "pendubot developers"
release = version = "0.2.0"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "pendubot_sphinx",
]

exclude_patterns = ["_build"]
html_theme = "alabaster"
html_theme_options = {"page_width": "1100px", "sidebar_width": "230px"}
html_static_path: list[str] = []
html_title = "pendubot API reference"

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"ignore-module-all": True}  # every public name of a module
autodoc_inherit_docstrings = False  # a Gymnasium or SB3 method's docstring is theirs to document
autoclass_content = "class"

numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

nitpicky = True
#: the libraries the package builds on, and the standard library: not documented here
EXTERNAL = (
    "numpy",
    "np",
    "NDArray",
    "ArrayLike",
    "numpy.typing",
    "npt",
    "gymnasium",
    "gym",
    "stable_baselines3",
    "sb3_contrib",
    "torch",
    "optuna",
    "scipy",
    "matplotlib",
    "pygame",
    "pathlib",
    "collections",
    "typing",
    "types",
    "contextlib",
    "argparse",
    "dataclasses",
    "enum",
    "io",
    "os",
    "json",
    "numba",
    "control",
    "abc",
    "ast",
)
nitpick_ignore_regex = [
    # private names (a leading underscore in any part) are not documented, by design
    ("py:.*", r"(.*\.)?_[A-Za-z]\w*(\..*)?"),
    ("py:.*", rf"({'|'.join(EXTERNAL)})(\..*)?"),
    ("py:class", r"(dict|list|tuple|set|type)\[.*"),
    ("py:class", r"(str|int|float|bool|bytes|dict|list|tuple|set|frozenset|object|type|None|"
                 r"Any|Callable|Iterator|Iterable|Sequence|Mapping|Path|SupportsFloat|"
                 r"TextIO|BaseException|Exception|KeyboardInterrupt|TracebackType|ModuleType|"
                 r"ModuleSpec|Generator|TypeVar|Protocol|Literal|ClassVar|Self|FloatArray|"
                 r"Frame|_P|T)"),
]  # fmt: skip
