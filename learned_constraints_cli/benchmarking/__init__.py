"""The benchmark runner behind ``learned-constraints benchmark``: scenarios, jobs in fresh processes,
results as CSV, OMPL benchmark logs and a summary. The measuring scripts stay in ``benchmarks/``."""
