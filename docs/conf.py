"""Sphinx configuration of the warplane documentation site.

Build:  python -m sphinx -W --keep-going -b html docs docs/_build/html   (pip install -e ".[docs]")
Open:   docs/_build/html/index.html

Pages are Markdown (MyST); the three notebooks are rendered from their executed copies in
docs/notebooks/ (``nb_execution_mode = "off"``; ``python docs/refresh_notebooks.py`` executes
notebooks/*.ipynb and stores the copies), and the API reference is generated from the docstrings.
"""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

import warplane  # noqa: E402

project = "warplane"
author = "the warplane developers"
copyright = "2026, the warplane developers"
release = warplane.__version__
version = release

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]

source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "**/.ipynb_checkpoints", "refresh_notebooks.py", "make_live_still.py"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "off"
nb_merge_streams = True

autosummary_generate = True
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True

html_theme = "furo"
html_title = f"warplane {release}"
html_static_path = ["_static"]
html_css_files = ["custom.css"]
suppress_warnings = ["myst.header"]
