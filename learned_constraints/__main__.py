"""``python -m learned_constraints`` runs this distribution's ``learned-constraints`` console script.

The script is looked up in the installed package metadata (``pyproject.toml``'s
``[project.scripts]``) rather than imported by name: the command line stands on every package,
and this package, the lowest, imports none above it.
"""

import sys
from importlib.metadata import PackageNotFoundError, distribution

SCRIPT = "learned-constraints"

try:
    (entry_point,) = (point for point in distribution("learned-constraints").entry_points if point.name == SCRIPT)
except (PackageNotFoundError, ValueError):
    sys.exit(f"The '{SCRIPT}' console script is not installed: run 'pip install -e .' in the repository first.")
sys.exit(entry_point.load()())
