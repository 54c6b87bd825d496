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
    "sphinx.ext.mathjax",
    "numpydoc",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"daimyo-mdao {release}"
html_static_path = ["_static"]

# API reference: every module of the three packages, one page per package (generated into
# api/ by gen_pages.api_pages). Nothing is mocked: the optional dependencies (pyoptsparse,
# mpi4py) are imported lazily by the code, and a mocked mpi4py would make OpenMDAO
# believe it runs under MPI.
autodoc_default_options = {"members": True, "ignore-module-all": True}
autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

suppress_warnings = ["myst.header"]


def _cache_numpydoc_template() -> None:
    """Compile numpydoc's docstring template once per builder, not once per docstring.

    numpydoc's ``get_doc_object`` builds a Jinja environment and compiles its template on
    every call; with autodoc of the whole package that was 60 % of the build's time.
    The replacement does the same with the compiled template kept. Where numpydoc's
    internals differ from the ones this was written for (1.11), it is left alone.
    """
    try:
        import numpydoc.numpydoc as nd
        from numpydoc import docscrape_sphinx as ds

        parts = (ds.BuiltinTemplateLoader, ds.FileSystemLoader, ds.SandboxedEnvironment,
                 ds.get_doc_object_orig, ds.SphinxClassDoc, ds.SphinxFunctionDoc,
                 ds.SphinxObjDoc, nd.get_doc_object)
    except (ImportError, AttributeError):
        return
    del parts
    templates: dict[int, object] = {}
    template_dirs = [str(Path(ds.__file__).parent / "templates")]

    def get_doc_object(obj, what=None, doc=None, config=None, builder=None):
        config = {} if config is None else config
        key = id(builder)
        if key not in templates:
            if builder is not None:
                loader = ds.BuiltinTemplateLoader()
                loader.init(builder, dirs=template_dirs)
            else:
                loader = ds.FileSystemLoader(template_dirs)
            env = ds.SandboxedEnvironment(loader=loader)
            templates[key] = env.get_template("numpydoc_docstring.rst")
        config["template"] = templates[key]
        return ds.get_doc_object_orig(obj, what=what, doc=doc, config=config,
                                      class_doc=ds.SphinxClassDoc,
                                      func_doc=ds.SphinxFunctionDoc,
                                      obj_doc=ds.SphinxObjDoc)

    nd.get_doc_object = get_doc_object




def _write_if_changed(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def _generate(app) -> None:  # noqa: ARG001
    from gen_pages import api_pages, architecture_page, cli_page

    out = HERE / "_generated"
    _write_if_changed(out / "architecture_blocks.rst", architecture_page())
    with contextlib.redirect_stderr(io.StringIO()):
        _write_if_changed(out / "cli_help.rst", cli_page())
    for name, text in api_pages().items():
        _write_if_changed(HERE / "api" / f"{name}.rst", text)


def setup(app):
    """Generate the pages drawn from the code before Sphinx reads the sources."""
    _cache_numpydoc_template()  # here: the numpydoc extension is loaded by now
    app.connect("builder-inited", _generate)
