"""Benchmarks of learned against analytic constraints: scenarios, the runner, OMPL logs, summaries.

Not an installed package: import it from a clone of the repository (its root on ``sys.path``).
"""
