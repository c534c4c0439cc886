"""Sphinx configuration: the reference pages in docs/*.md (MyST) and the API reference.

Build (warnings are errors): ``python -m sphinx -W --keep-going -b html docs <out>``,
or ``.ci/docs``. The API pages in ``docs/api/`` list one package per layer; autosummary walks
each package recursively, so a new module appears without editing a page.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# Document the checkout beside this file, not an installed copy elsewhere.
sys.path.insert(0, str(HERE.parent / "src"))
os.environ.setdefault("MUJOCO_GL", "egl")

import dexgrip  # noqa: E402

project = "dexgrip"
author = "dexgrip developers"
copyright = "dexgrip developers"  # noqa: A001
release = dexgrip.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
templates_path = ["_templates"]
# docs/figures/*.md are tables the experiments write beside their CSVs and plots; the
# reference pages quote them.
exclude_patterns = ["_build", "figures/*.md"]

# --- API reference --------------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    # A package's __init__ re-exports names defined in its modules; document each name once,
    # where it is defined.
    "ignore-module-all": True,
}
autodoc_member_order = "bysource"
# Methods that override Gymnasium's (step, reset, render) keep Gymnasium's text out of our
# reference: Gymnasium documents them, and its docstrings are not written for our parser.
autodoc_inherit_docstrings = False
autodoc_typehints = "description"
autodoc_class_signature = "separated"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True

# --- Markdown pages -------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

html_theme = "alabaster"
html_title = f"dexgrip {release}"
html_theme_options = {"description": "Hierarchical RL on the FESTO four-finger gripper"}
