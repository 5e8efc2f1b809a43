"""``python -m learned_constraints`` runs the command line (:mod:`learned_constraints_cli`).

The one import of this package that runs upwards: the command line stands on every package,
and this module is its second entry point besides the ``learned-constraints`` script.
"""

import sys

from learned_constraints_cli.cli import main

sys.exit(main())
