"""Sphinx configuration of the ehss-design documentation (``sphinx-build -W -b html docs docs/_build``)."""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))           # document this checkout, not an installed copy
os.environ.setdefault("MPLBACKEND", "Agg")  # autodoc imports the plotting modules; nothing is drawn

import ehss_design  # noqa: E402

project = "ehss-design"
author = "ehss-design contributors"
release = version = ehss_design.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
    "sphinx-mathjax-offline",   # MathJax 3 copied into _static/mathjax: the maths renders offline, no CDN
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "notebooks/README.md", "notebooks/.ipynb_checkpoints"]

# API pages: automodule per module (members from each module's __all__), no generated stubs.
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "none"          # the numpydoc sections give the types
autosummary_generate = False
numpydoc_show_class_members = False  # autodoc lists the members
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# The notebooks are rendered from their committed outputs, never executed here.
nb_execution_mode = "off"
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

intersphinx_mapping = {}            # no network at build time: plain text for outside names

html_theme = "alabaster"
html_title = f"ehss-design {version}"


def _unlink_missing_repository_files(app, docname, source):
    """Links from a page to repository files outside ``docs/`` that this checkout lacks become plain text.

    The generated design-file reference links the example design files; in a checkout without
    them the link text stays and the broken link goes (any other unresolved link still fails -W).
    """
    import re

    page = Path(app.srcdir, docname).parent

    def replace(match):
        target = match.group(2)
        if target.startswith("../") and not (page / target).resolve().exists():
            return match.group(1)
        return match.group(0)

    source[0] = re.sub(r"\[([^\]]+)\]\((\.\./[^)#\s]+)\)", replace, source[0])


def setup(app):
    app.connect("source-read", _unlink_missing_repository_files)
