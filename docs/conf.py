"""Sphinx configuration of the intentdemo site: ``pip install -e ".[docs]"``, then
``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (the README, "Documentation").

The site is built offline (no intersphinx, no remote script, font or image) from

* the Markdown pages of docs/ (myst-parser): the README is the front page, and a page that
  index.md does not list is added at the end of its user guide (site_checks.py);
* the gallery (sphinx-gallery): every numbered script in examples/<topic>/, executed at build
  time, its printed output and figures beside its code; a failing example fails the build;
* the API reference (autodoc, autosummary): api/index.rst lists the public API by topic,
  api/modules.rst has one generated page per module of the package.

With ``-W`` every warning is an error; _ext/site_checks.py adds the project's own (an unresolved
cross-reference into the package, a public name without a docstring, a stale YAML reference).
"""

from __future__ import annotations

import sys
from pathlib import Path

import intentdemo

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

project = "intentdemo"
author = "the intentdemo contributors"
release = version = intentdemo.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
    "site_checks",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_ext", "inference"]
templates_path = ["_templates"]
nitpicky = True                         # every cross-reference must resolve (site_checks.py)
default_role = "code"                   # `x` is code, in a docstring as in Markdown

# Sphinx's own theme: its sidebar shows the current branch of the table of contents only. (A
# theme drawing the whole tree on every page, furo, took 1.7× the CPU time of the whole build:
# the tree has ~180 pages.)
html_theme = "alabaster"
html_theme_options = {"description": "strategic intent demonstration in general-sum dynamic games",
                      "page_width": "1240px", "sidebar_width": "270px", "fixed_sidebar": True,
                      "show_relbars": True}
html_title = f"intentdemo {release}"
html_show_sourcelink = False
html_show_copyright = False

# -- Markdown pages (myst-parser) ------------------------------------------------------------
myst_heading_anchors = 3                # links to docs/x.md#a-heading resolve
# No dollar-maths: the pages and docstrings write their maths in Unicode (θ̂, ρ1, Σⱼ), which a
# browser renders as text; MathJax would be a remote script (offline is the rule here).

# -- API reference (autodoc, autosummary) ----------------------------------------------------
# The docstrings are reST prose; no Google/NumPy sections, hence no napoleon (which would read
# "x: text" lines of field comments as types).
autosummary_generate = True
autosummary_ignore_module_all = True    # every module of the package gets its page
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True,
                           "member-order": "bysource"}
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True        # defaults as written (GameOptions(), not a repr)
autodoc_class_signature = "separated"

# -- The gallery (sphinx-gallery) ------------------------------------------------------------
#: The gallery's sections in order, one folder of examples/ each (its README.txt has the title).
#: A new folder is listed here (sphinx-gallery names it otherwise).
TOPICS = ["getting_started", "hypotheses", "solvers", "inference", "constraints"]

sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/\d\d_",      # execute every numbered example, not only plot_*.py
    "subsection_order": [f"../examples/{topic}" for topic in TOPICS],
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,     # a failing example fails the build
    "doc_module": ("intentdemo",),
    "backreferences_dir": "api/generated/backreferences",
    "download_all_examples": False,
    "min_reported_time": float("inf"),  # no per-example timings: they differ from run to run
    "write_computation_times": False,
    "show_memory": False,
    "show_signature": False,
}
