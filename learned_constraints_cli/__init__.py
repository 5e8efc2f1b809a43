"""The ``learned-constraints`` command line and the benchmark runner: the application on top.

It stands on :mod:`learned_constraints` (models and their OMPL constraint), :mod:`problems` and
:mod:`planners`; none of them imports it. ``main`` parses the arguments and calls the library.
"""

from .cli import main

__all__ = ["main"]
