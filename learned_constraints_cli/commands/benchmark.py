"""``learned-constraints benchmark``: learned against analytic constraints over many seeded runs.

A thin layer over :mod:`learned_constraints_cli.benchmarking.run`.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from learned_constraints_cli.benchmarking.run import BenchmarkOptions, run_benchmark


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``benchmark`` sub-parser's description, arguments and ``run``."""
    parser.description = (
        "Plan each problem RUNS times per constraint, each run in a fresh process with its own seed. "
        "Writes DIR/results.csv (a row per run, kept as runs finish), DIR/results.log (OMPL benchmark log "
        "for ompl_benchmark_statistics / Planner Arena), DIR/ompl/<problem>.log, DIR/summary.md and "
        "DIR/summary.png. Exit 0: every run finished; 1: some runs crashed; 2: bad input."
    )
    parser.add_argument(
        "--problem",
        action="append",
        required=True,
        metavar="NAME",
        help="problem name (repeat for several), e.g. hourglass, hourglass-obstacles",
    )
    parser.add_argument(
        "--constraint",
        action="append",
        required=True,
        metavar="KIND",
        help="analytic, ecomann, vae (trained on the problem's dataset, cached) or a model file; repeat",
    )
    parser.add_argument(
        "--runs", type=int, default=None, help="runs per problem and constraint (default: the scenario's, 20)"
    )
    parser.add_argument(
        "--time", type=float, default=None, help="planning-time cap per run [s] (default: the scenario's, 60)"
    )
    parser.add_argument("--workers", type=int, default=1, help="runs at once in local processes (default 1)")
    parser.add_argument(
        "--out", default="benchmark-results", metavar="DIR", help="output folder (default benchmark-results)"
    )
    parser.add_argument("--resume", action="store_true", help="continue the benchmark in DIR, skipping finished runs")
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="run on a Ray cluster at ADDRESS ('auto', ray://host:10001, or 'local'); needs the ray extra",
    )
    parser.add_argument("--seed", type=int, default=1, help="run r uses seed SEED + r (default 1; OMPL ignores 0)")
    parser.add_argument("--cache", metavar="DIR", default=None, help="folder of trained models (default DIR/models)")
    parser.add_argument(
        "--start-method",
        default="spawn",
        choices=("spawn", "forkserver"),
        help="how each run's fresh process starts: spawn (default) or forkserver (libraries imported once)",
    )
    parser.add_argument(
        "--no-count-projections",
        action="store_true",
        help="do not wrap project() to count projections and failures (times the bare planner)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    options = BenchmarkOptions(
        problems=tuple(args.problem),
        constraints=tuple(args.constraint),
        out=Path(args.out),
        runs=args.runs,
        time_limit=args.time,
        workers=args.workers,
        resume=args.resume,
        ray_address=args.ray,
        seed=args.seed,
        cache_dir=None if args.cache is None else Path(args.cache),
        count_projections=not args.no_count_projections,
        start_method=args.start_method,
        progress=not args.no_progress,
    )
    try:
        report = run_benchmark(options)
    except KeyboardInterrupt:
        # The finished runs are already in results.csv. Exit at once: after an interrupt the
        # process pool's manager thread can block the interpreter's exit (CPython joins it).
        sys.stderr.write(
            f"learned-constraints benchmark: interrupted; the finished runs are kept in {options.out}/results.csv: "
            "run the same command with --resume to finish.\n"
        )
        sys.stderr.flush()
        sys.stdout.flush()
        os._exit(130)
    crashed = sum(bool(r.get("error")) for r in report.rows)
    solved = sum(bool(r.get("solved")) for r in report.rows)
    sys.stdout.write(
        f"{len(report.rows)} runs ({report.n_ran} run now, {len(report.rows) - report.n_ran} resumed), "
        f"{solved} solved, "
        f"{crashed} crashed; wall time {report.wall_s:.1f} s; results in {report.out}/ "
        "(results.csv, results.log, summary.md, summary.png)\n"
    )
    sys.stdout.write((report.out / "summary.md").read_text())
    return 1 if crashed else 0
