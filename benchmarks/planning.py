"""The planning benchmark: the five built-in problems, planned on analytic and on learned constraints.

Runs the benchmark runner of ``learned-constraints benchmark`` (every run a fresh process, run r
with seed 1 + r) and prints its summary: per problem and constraint the runs solved, planning
time, path length and the true constraint error along each path. A learned constraint is trained
by the runner with the model's defaults on the scenario's dataset (robot datasets through the
poses of their sites), cached in ``OUT/models``.

    python -m benchmarks.planning [--problems P ...] [--constraints analytic ecomann] [--runs 20]
        [--time S] [--workers 2] [--out DIR] [--write]

``--out`` keeps the runs, the trained models and the runner's own outputs (OMPL's log format,
``summary.md``, ``summary.png``; default a temporary folder); an interrupted benchmark rerun with
the same ``--out`` resumes. ``--write`` puts the table into docs/results.md, the picture into
docs/figures/planning.png (``figures/planning.png`` beside the page) and a short table (solved,
median time, worst path error) into the README's results section.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from benchmarks.results_page import REPO, add_write_options, write_section
from learned_constraints_cli.benchmarking.run import BenchmarkOptions, run_benchmark
from learned_constraints_cli.benchmarking.summary import format_markdown, summary_table
from problems.registry import problem_names

FIGURE = Path("figures") / "planning.png"
"""The runner's summary picture, relative to the results page's folder (docs/)."""
README = REPO / "README.md"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problems", nargs="+", default=problem_names(), help="problems (default: all five)")
    parser.add_argument("--constraints", nargs="+", default=["analytic", "ecomann"], help="analytic, ecomann, vae")
    parser.add_argument("--runs", type=int, default=20, help="runs per problem and constraint (default 20)")
    parser.add_argument("--time", type=float, default=None, help="planning-time cap per run [s] (default 60)")
    parser.add_argument("--workers", type=int, default=2, help="runs at once (default 2)")
    parser.add_argument("--out", type=Path, default=None, help="folder of the runs and models (default: temporary)")
    add_write_options(parser)
    parser.add_argument("--readme", type=Path, default=README, help=argparse.SUPPRESS)  # for the tests
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        out = args.out if args.out is not None else Path(scratch) / "benchmark"
        options = BenchmarkOptions(
            problems=tuple(args.problems),
            constraints=tuple(args.constraints),
            out=out,
            runs=args.runs,
            time_limit=args.time,
            workers=args.workers,
            resume=(out / "benchmark.json").is_file(),
        )
        report = run_benchmark(options)
        entries = summary_table(report.rows, args.problems, args.constraints)
        table = format_markdown(entries)
        print(table, flush=True)
        if args.write:
            figure = args.page.parent / FIGURE
            figure.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(out / "summary.png", figure)
            body = (
                "## Planning benchmark: the built-in problems, analytic and learned\n\n"
                f"{args.runs} runs per problem and constraint (seeds 1 to {args.runs}), {args.workers} at once, "
                "each in a fresh process with the planner's defaults. Learned models trained once by the runner "
                "with the model's defaults on each problem's dataset; on a robot's dataset ECoMaNN sees the poses "
                "of the dataset's sites.\n\n"
                f"{table}\n![success, planning time and path error per problem]({FIGURE.as_posix()})"
            )
            write_section("planning", _command(args), body, args.page)
            write_section("planning", _command(args), _short_table(entries), args.readme)
    return 0


def _short_table(entries: list[dict]) -> str:
    """The README's table: per problem and constraint the runs solved, median time, worst path error."""
    lines = [
        "| problem | constraint | solved | median plan time | largest true error on any path |",
        "|---|---|---|---|---|",
    ]
    for entry in entries:
        lines.append(
            f"| {entry['problem']} | {entry['constraint']} | {entry['solved']}/{entry['runs']} | "
            f"{entry['time_median']:.2f} s | {entry['max_error_worst']:.1e} |"
        )
    return "\n".join(lines)


def _command(args: argparse.Namespace) -> str:
    """The command line of this run, as a user would type it (without ``--out`` and the tests' ``--page``)."""
    parts = ["python -m benchmarks.planning"]
    if list(args.problems) != problem_names():
        parts.append("--problems " + " ".join(args.problems))
    if list(args.constraints) != ["analytic", "ecomann"]:
        parts.append("--constraints " + " ".join(args.constraints))
    parts += [f"--runs {args.runs}"] + ([] if args.time is None else [f"--time {args.time:g}"])
    parts += [f"--workers {args.workers}", "--write"]
    return " ".join(parts)


if __name__ == "__main__":
    sys.exit(main())
