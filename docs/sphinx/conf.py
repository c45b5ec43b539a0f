"""Sphinx configuration of dcg's API reference: ``make docs`` builds it into ``docs/_build/html``."""

project = "dcg"
author = "dcg contributors"
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "myst_parser",
]
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_typehints = "description"
autodoc_member_order = "bysource"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # "Attributes:" as fields, so that a property listed there is not described twice
myst_heading_anchors = 3
# links to repository files outside the reference; and the shape words of "(tensor [n, goal_dim])" types, which
# match attributes of several classes
suppress_warnings = ["myst.xref_missing", "ref.python"]
exclude_patterns = ["_build"]
html_theme = "alabaster"
