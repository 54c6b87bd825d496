"""Sphinx configuration of the daimyo-mdao documentation (``make docs``).

Pages are MyST Markdown; the API reference is autodoc/autosummary with numpydoc.
Two pages are generated at build time from the code itself, so they cannot drift:
``_generated/architecture_blocks.rst`` (the XDSM blocks and data flows, from the same
description the model is built from) and ``_generated/cli_help.rst`` (every
subcommand's ``--help``).
"""

from __future__ import annotations

import contextlib
import io
import sys
from pathlib import Path

import daimyo_mdao

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

project = "daimyo-mdao"
author = "the daimyo-mdao developers"
copyright = "the daimyo-mdao developers, Apache-2.0"  # noqa: A001
release = daimyo_mdao.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"daimyo-mdao {release}"
html_static_path = ["_static"]

# API reference: every module of the three packages. Nothing is mocked: the optional
# dependencies (pyoptsparse, mpi4py) are imported lazily by the code, and a mocked mpi4py
# would make OpenMDAO believe it runs under MPI.
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "ignore-module-all": True}
autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

suppress_warnings = ["myst.header"]


def _write_if_changed(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def _generate(app) -> None:  # noqa: ARG001
    from gen_pages import architecture_page, cli_page

    out = HERE / "_generated"
    _write_if_changed(out / "architecture_blocks.rst", architecture_page())
    with contextlib.redirect_stderr(io.StringIO()):
        _write_if_changed(out / "cli_help.rst", cli_page())


def setup(app):
    """Generate the pages drawn from the code before Sphinx reads the sources."""
    app.connect("builder-inited", _generate)
