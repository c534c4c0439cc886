"""Sphinx configuration: the reference pages in docs/*.md (MyST) and the API reference.

Build (warnings are errors): ``python -m sphinx -W --keep-going -b html docs <out>``,
or ``.ci/docs``. The API pages in ``docs/api/`` list one package per layer; autosummary walks
each package recursively, so a new module appears without editing a page.
"""

from __future__ import annotations

import importlib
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
copyright = "dexgrip developers"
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


def _defining_class(name: str) -> type | None:
    """The class of the member ``name`` (``package.module.Class.member``), if it is one."""
    parts = name.split(".")
    for split in range(len(parts) - 1, 0, -1):
        try:
            owner = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        for part in parts[split:-1]:
            owner = getattr(owner, part, None)
        return owner if isinstance(owner, type) else None
    return None


def _drop_foreign_docstrings(app, what, name, obj, options, lines) -> None:
    """Keep docstrings inherited from outside dexgrip (Gymnasium's ``Env.step``) out.

    A method without its own docstring inherits its base's: from a dexgrip base class that is
    what we want; Gymnasium's docstrings are Gymnasium's reference, not written for this
    parser, and would only repeat it.
    """
    if what not in ("method", "property", "attribute") or getattr(obj, "__doc__", None):
        return
    cls = _defining_class(name)
    member = name.rsplit(".", 1)[-1]
    for base in cls.__mro__[1:] if cls else ():
        if member in vars(base):
            if not base.__module__.startswith("dexgrip"):
                lines.clear()
            return


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _drop_foreign_docstrings)
