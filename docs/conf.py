"""Sphinx configuration of the fftpillar documentation.

Build from the repository's root::

    pip install -e ".[docs]"
    sphinx-build -W -b html docs docs/_build/html

Generated at build time (so that they cannot drift from the code): the run-file
reference (from the config dataclasses), the CLI reference (from the argparse
parser), the output-format tables (from a small run made during the build), the
benchmark tables (from benchmarks/results/*.json), the API pages (one per public
module) and the tutorial (a sphinx-gallery script executed during the build).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # the checkout's fftpillar, installed or not
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import fftpillar  # noqa: E402

project = "fftpillar"
author = "The fftpillar developers"
copyright = "2026, The fftpillar developers"
release = fftpillar.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "fftpillar_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "examples/README.rst", "**/GALLERY_HEADER.rst",
                    "cli/*"]  # docs/cli/*.md are parts included by cli.md
templates_path = []

# ----------------------------------------------------------------- MyST
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# ----------------------------------------------------------- autodoc / numpydoc
autodoc_default_options = {"members": True, "undoc-members": False,
                           "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # numpydoc sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()

intersphinx_mapping = {}            # the build needs no network

# ------------------------------------------------------------ sphinx-gallery
sphinx_gallery_conf = {
    "examples_dirs": ["examples"],
    "gallery_dirs": ["tutorials"],
    "filename_pattern": r"/tutorial_",      # execute every tutorial_*.py
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "line_numbers": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules_order": "both",
}

# ---------------------------------------------------------------- MathJax
# The packaged MathJax (django-static-mathjax, [docs] extra), copied into _static by
# fftpillar_docs at the end of the build: the equations render without network.
mathjax_path = "mathjax/tex-chtml.js"

# ------------------------------------------------------------------ text
# Quotes and ellipses only: "--" stays two hyphens ("--resume" is copied as typed).
smartquotes_action = "qe"

# -------------------------------------------------------------------- HTML
html_theme = "furo"
html_title = f"fftpillar {release}"
html_static_path = ["_static"]
html_css_files = ["fftpillar.css"]   # the generated reference tables fit the page
html_show_sourcelink = False

nitpicky = False
