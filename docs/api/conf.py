"""Sphinx configuration of the API reference: ``make docs`` builds it into docs/_build/html.

The pages are generated from the docstrings (autodoc, Google style through napoleon). Nothing is
fetched at build time (no intersphinx), so references to other projects' objects (numpy, torch,
OMPL, ...) are not resolved and not reported; a reference to an object of this project that does
not exist is an error under ``-n -W`` (tests/test_docs.py builds the pages that way).
"""

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

project = "learned-constraints"
copyright = "the learned-constraints authors"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]
exclude_patterns = ["_build"]

autodoc_default_options = {"ignore-module-all": True, "member-order": "bysource", "show-inheritance": True}
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autoclass_content = "class"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

html_theme = "alabaster"
html_title = "learned-constraints API reference"

EXTERNAL = (
    "numpy", "np", "npt", "numba", "llvmlite", "torch", "ompl", "ob", "og", "mujoco", "scipy", "sklearn", "matplotlib",
)  # fmt: skip
"""Other projects' modules (and the names this project imports them as), whose objects have no page
here."""
STANDARD_LIBRARY = (
    "pathlib", "os", "collections", "typing", "dataclasses", "enum", "argparse", "concurrent", "io", "types",
)  # fmt: skip
nitpick_ignore_regex = [(r"py:.*", rf"({'|'.join(EXTERNAL + STANDARD_LIBRARY)})(\..*)?")]


def _no_inline_attribute_type(app, what, name, obj, options, lines):
    """Keep napoleon from reading an attribute's first words up to a colon as its type.

    Google style lets an attribute's docstring open with its type (``int: The count.``); this
    project's never do, and their first sentence often holds a colon. An empty comment as the first
    line (napoleon skips blank lines, not comments) leaves it no type to read.
    """
    if what in {"attribute", "data", "property"} and lines and ":" in lines[0]:
        lines[:0] = ["..", ""]


def _skip_generated_request_methods(app, what, name, obj, skip, options):
    """scikit-learn's ``set_*_request`` methods, added to every estimator, are not this project's API."""
    if name.startswith("set_") and name.endswith("_request"):
        return True
    return None


def _public_bases(app, name, obj, options, bases):
    """A class's private bases (``_PlanningModel``) have no page: list their public bases instead."""
    i = 0
    while i < len(bases):
        if bases[i].__name__.startswith("_"):
            bases[i : i + 1] = [base for base in bases[i].__bases__ if base not in bases]
        else:
            i += 1


def setup(app):
    app.connect("autodoc-process-bases", _public_bases)
    app.connect("autodoc-process-docstring", _no_inline_attribute_type, priority=400)
    app.connect("autodoc-skip-member", _skip_generated_request_methods)
