"""Sphinx configuration of the pathfollow documentation, built by ``make docs``.

Tools: Sphinx with MyST-parser (pages in Markdown, maths in ``$...$``), autodoc and
autosummary with numpydoc (the package's docstrings are numpydoc), sphinx-gallery (the
``examples/`` scripts run at build time and their figures become the gallery), the furo
theme, and MathJax served from the site itself (sphinx-mathjax-offline), so the pages
read correctly without a network. The build runs with ``-W --keep-going``: a warning
fails it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS / "_ext"))

# The gallery's examples run inside this process: headless, and with JAX set up the way
# pathfollow's own command line sets it up.
os.environ.setdefault("MPLBACKEND", "Agg")

import pathfollow  # noqa: E402  (after the backend is chosen)

# The closed loops of the examples are chains of tiny kernels that run about twice as
# fast on one core (README, "Performance"); the persistent compilation cache lets a
# second build reuse the compiled loops. Called before anything imports equinox.
pathfollow.configure(one_core=True, compilation_cache=True)

project = "pathfollow"
author = "the pathfollow developers"
copyright = "the pathfollow developers, MIT licence"
version = release = pathfollow.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",
    "sphinx_gallery.gen_gallery",
    "pathfollow_docs",  # docs/_ext: pages generated from the code
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# Straight quotes stay straight: option values and code-like text get copied into shells.
smartquotes = False
templates_path = ["_templates"]
# _generated/ holds fragments that pages include; they are not pages of their own.
exclude_patterns = ["_build", "_generated", "**/GALLERY_HEADER.rst", "Thumbs.db", ".DS_Store"]

# --- MyST ---------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist", "attrs_inline"]
myst_heading_anchors = 3

# --- API reference ------------------------------------------------------------------
autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections already give the types
numpydoc_show_class_members = False  # members are documented in place by autodoc
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# --- Examples gallery ---------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"plot_",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "abort_on_example_error": True,
    "capture_repr": (),
    "min_reported_time": 0,
    "show_memory": False,
    "show_signature": False,
    "doc_module": (),
    "backreferences_dir": None,
}

# --- HTML ---------------------------------------------------------------------------
html_theme = "furo"
html_title = f"pathfollow {release}"
html_static_path = ["_static"]
html_css_files = ["pathfollow.css"]
html_show_sourcelink = False
html_copy_source = False
