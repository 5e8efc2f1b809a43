"""Hundreds of OMPL solves in one process: does memory grow, does anything crash?

Plans the hourglass again and again (each plan: one RRT* solve per stage, without transition sliding)
and prints the resident memory after a warm-up and at the end.

    python benchmarks/many_solves.py [--solves 500]
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import ompl.util as ou

from planners import SMPOptions, plan
from problems import get_problem


def resident_megabytes() -> float:
    """This process's resident set size [MB] (Linux)."""
    with open(f"/proc/{os.getpid()}/statm") as handle:
        pages = int(handle.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--solves", type=int, default=500)
    parser.add_argument("--warmup", type=int, default=30)
    args = parser.parse_args()
    ou.setLogLevel(ou.LOG_ERROR)
    problem = get_problem("hourglass-obstacles")
    options = SMPOptions(planner="rrtstar", n_candidates=1, max_iterations=150, patience=100, slide_transitions=False)
    solves_per_plan = problem.n_stages
    n_plans = -(-args.solves // solves_per_plan)
    warm_plans = -(-args.warmup // solves_per_plan)
    started = time.perf_counter()
    solved = 0
    baseline = None
    for index in range(n_plans):
        solved += plan(problem, options).solved
        if index + 1 == warm_plans:
            gc.collect()
            baseline = resident_megabytes()
            print(f"after {(index + 1) * solves_per_plan} solves: {baseline:.1f} MB", flush=True)
    gc.collect()
    final = resident_megabytes()
    print(
        f"after {n_plans * solves_per_plan} solves: {final:.1f} MB; growth since warm-up "
        f"{final - baseline:+.1f} MB; {solved}/{n_plans} plans solved; {time.perf_counter() - started:.0f} s"
    )


if __name__ == "__main__":
    main()
