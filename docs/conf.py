"""Sphinx configuration: the reference pages in docs/*.md (MyST) and the API reference.

Build (warnings are errors): ``python -m sphinx -W --keep-going -b html docs <out>``,
or ``.ci/docs``. The API pages in ``docs/api/`` list one package per layer; autosummary walks
each package recursively, so a new module appears without editing a page.
"""

from __future__ import annotations

import importlib
import os
import re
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
# `name` in a docstring (Markdown's inline code, as the env docstrings write it) is code.
default_role = "code"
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


_MD_HEADING = re.compile(r"^(#{2,4}) (.+?)\s*$")
_MD_RULE = re.compile(r"^\|(\s*:?-{3,}:?\s*\|)+$")


def _cells(row: str) -> list[str]:
    return [cell.strip() for cell in row.strip().strip("|").split("|")]


def _markdown_to_rst(app, what, name, obj, options, lines) -> None:
    """Render the Markdown parts of a docstring (Gymnasium-style sections, pipe tables).

    The env docstrings follow Gymnasium's: ``## Action Space`` headings and Markdown tables.
    Headings become rubrics and tables become ``list-table`` directives; the rest of a
    docstring is reStructuredText already.
    """
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        heading = _MD_HEADING.match(line)
        if heading:
            out += [f".. rubric:: {heading.group(2)}", ""]
            i += 1
            continue
        if (
            line.lstrip().startswith("|")
            and i + 1 < len(lines)
            and _MD_RULE.match(lines[i + 1].strip())
        ):
            indent = line[: len(line) - len(line.lstrip())]
            rows = [_cells(line)]
            i += 2
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            out += [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
            for row in rows:
                for k, cell in enumerate(row):
                    out.append(f"{indent}   {'* -' if k == 0 else '  -'} {cell or '..'}")
            out.append("")
            continue
        out.append(line)
        i += 1
    lines[:] = out


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _drop_foreign_docstrings)
    app.connect("autodoc-process-docstring", _markdown_to_rst)
