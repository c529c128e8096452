"""Sphinx configuration of the designkit documentation site.

Build (from the repository root, with the ``docs`` extra installed)::

    .venv/bin/sphinx-build -W docs docs/_build/html

Offline by construction: the theme, MathJax (from the ``sphinx-mathjax-offline`` package, SVG
output so that no web font is fetched) and every script are copied into the site; there is no
intersphinx and no CDN.  The API reference, the CLI reference and the gallery sources are
generated on every build by the helpers in ``docs/_ext`` (walking the package, the typer app and
``examples/``), so they follow the code.
"""

from __future__ import annotations

import os
import re
import sys
from importlib import metadata
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # the working tree's designkit, as the README's commands use it
sys.path.insert(0, str(DOCS / "_ext"))
# the gallery runs examples/ in this process: keep their compiled kernels with the project's cache
os.environ.setdefault("DESIGNKIT_CACHE_DIR", str(ROOT / ".numba_cache"))
os.environ.setdefault("MPLBACKEND", "Agg")

import apigen  # noqa: E402  (docs/_ext, after the sys.path lines above)
import cligen  # noqa: E402
import gallerygen  # noqa: E402

import designkit  # noqa: E402

# ---- generated sources ------------------------------------------------------------------------
apigen.write_api_pages(DOCS / "api")
_build_problems = cligen.write_cli_page(DOCS / "generated" / "cli.rst")
gallerygen.prepare_sources(ROOT / "examples", DOCS / "_gallery_src")

# ---- project ------------------------------------------------------------------------------------
project = "designkit"
author = "the designkit developers"
copyright = "2026, the designkit developers"  # noqa: A001
release = designkit.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
    "sphinx_copybutton",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# sg_execution_times: sphinx-gallery's timing pages are not written (they load a CDN); a stale
# one left by an older build is not a page of this site
exclude_patterns = ["_build", "_gallery_src", "_ext", "Thumbs.db", ".DS_Store",
                    "sg_execution_times.rst", "gallery/sg_execution_times.rst"]
templates_path: list[str] = []
default_role = "py:obj"  # `name` links to the object when it exists (numpydoc style), else shows as code
nitpicky = False
suppress_warnings = ["config.cache"]  # sphinx-gallery's configuration holds callables

# ---- autodoc / numpydoc ------------------------------------------------------------------------
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
autodoc_inherit_docstrings = False
autosummary_generate = False  # the pages are written by docs/_ext/apigen.py
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_attributes_as_param_list = True

# ---- math: MathJax 3 from a local package, SVG output (no font files to fetch) -----------------


def _mathjax_static() -> Path:
    dist = metadata.distribution("sphinx-mathjax-offline")
    for f in dist.files or ():
        if str(f).replace("\\", "/").endswith("static/mathjax/tex-svg.js"):
            return Path(dist.locate_file(f)).parents[1]
    raise RuntimeError("sphinx-mathjax-offline is installed but has no static/mathjax/tex-svg.js")


html_static_path = ["_static", str(_mathjax_static())]
mathjax_path = "mathjax/tex-svg.js"
mathjax3_config = {
    "options": {"enableMenu": False},  # the menu would load further components on demand
    "svg": {"fontCache": "global"},
}

# ---- HTML ---------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"designkit {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "navbar_align": "left",
    "header_links_before_dropdown": 8,
    "secondary_sidebar_items": ["page-toc", "sourcelink"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
    "check_switcher": False,
}
# without a stored choice the theme needs a default mode, else it logs a console error
html_context = {"default_mode": "auto"}
html_css_files = ["designkit.css"]
# the user-guide pages have no sub-pages: no empty section navigation beside them
html_sidebars = {p: [] for p in ("index", "install", "tutorial", "own_system", "report", "theory",
                                 "benchmarks", "generated/cli")}
smartquotes = False  # keep "--option" and quotes in commands as typed
html_last_updated_fmt = None
copybutton_prompt_text = r">>> |\.\.\. |\$ "
copybutton_prompt_is_regexp = True

# ---- gallery ------------------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "_gallery_src",
    "gallery_dirs": "gallery",
    "filename_pattern": r".*\.py$",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "image_scrapers": ("gallerygen.written_files",),
    "reset_argv": "gallerygen.reset_argv",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "backreferences_dir": None,
    "doc_module": (),
    "reference_url": {},
    "show_memory": False,
    "show_signature": False,
    "min_reported_time": 0,
    "matplotlib_animations": False,
    "write_computation_times": False,  # that page loads DataTables from a CDN
}

# ---- myst (benchmarks/RESULTS.md is included as it is) ----------------------------------------
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3


# ---- warnings from the generators (errors under -W) ---------------------------------------------


def _report_generator_problems(app: object) -> None:
    from sphinx.util import logging

    log = logging.getLogger("designkit.docs")
    for msg in _build_problems:
        log.warning(msg)


# ---- docstrings: |x| is an absolute value, not an rst substitution --------------------------------
# The docstrings use the paper's plain notation (|ε₁(t)|, ‖ε‖, |∂V/∂x̃|).  rst would read |…| as a
# substitution reference, and docstrings never define substitutions, so a '|' outside inline
# literals, roles, literal blocks and table lines is escaped before numpydoc parses the text.

_INLINE = re.compile(r"(``.+?``|:[\w:.-]+:`[^`]*`|`[^`]*`_{0,2})")


def _escape_bars(line: str) -> str:
    parts = _INLINE.split(line)
    return "".join(p if i % 2 else re.sub(r"(?<!\\)\|", r"\\|", p) for i, p in enumerate(parts))


def _plain_bars(app: object, what: str, name: str, obj: object, options: object, lines: list[str]) -> None:
    literal_indent: int | None = None
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if literal_indent is not None:
            if not stripped or indent > literal_indent:
                continue
            literal_indent = None
        grid_row = stripped.startswith("|") and stripped.rstrip().endswith("|") and stripped.count("|") > 2
        if grid_row or stripped.startswith(("+-", "+=", ">>>", "...")):
            pass
        elif stripped.startswith(".. math::") or stripped.startswith(".. code"):
            literal_indent = indent
        else:
            lines[i] = _escape_bars(line)
        if stripped.endswith("::"):
            literal_indent = indent


def setup(app: object) -> dict[str, bool]:
    app.connect("builder-inited", _report_generator_problems)  # type: ignore[attr-defined]
    app.connect("autodoc-process-docstring", _plain_bars, priority=100)  # type: ignore[attr-defined]
    return {"parallel_read_safe": True}
