"""Scripts that measure the project (accuracy, speed, the paper's tables) and their results.

Not an installed package: run them from a clone of the repository, e.g.
``python -m benchmarks.ecomann_accuracy``. The benchmark runner they share with the command line
is installed, as :mod:`learned_constraints_cli.benchmarking`.
"""
