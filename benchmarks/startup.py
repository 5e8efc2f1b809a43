"""Start-up time of the command line and the planning packages, each in a fresh interpreter.

Run: ``python -m benchmarks.startup [--repeats 5] [--write]``. For each case prints the median wall
time of a fresh ``python -c`` that does it (interpreter start included) and whether torch was
imported; ``--write`` also puts the table into ``docs/results.md``. The analytic cases should stay
far below torch's own import time.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from benchmarks.results_page import add_write_options, write_section

CASES = {
    "python itself": "pass",
    "learned-constraints --help": (
        "from learned_constraints_cli.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass"
    ),
    "import planners": "import planners",
    "plan hourglass --constraint analytic, up to the first solve": (
        "from learned_constraints_cli.cli import build_parser\n"
        "args = build_parser('plan').parse_args(['plan', 'hourglass', '--constraint', 'analytic'])\n"
        "from problems.registry import get_problem\nget_problem(args.problem)"
    ),
    "import learned_constraints; lc.ECoMaNN (torch)": "import learned_constraints as lc\nlc.ECoMaNN",
}


def time_case(code: str, repeats: int) -> tuple[float, bool]:
    """Median seconds of a fresh interpreter running ``code``, and whether it imported torch."""
    probe = f"{code}\nimport sys\nsys.stderr.write(str('torch' in sys.modules))"
    seconds = []
    for _ in range(repeats):
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
        seconds.append(time.perf_counter() - started)
    return statistics.median(seconds), done.stderr.strip().endswith("True")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    add_write_options(parser)
    args = parser.parse_args(argv)
    rows = ["| case | median wall time | torch imported |", "|---|---|---|"]
    for name, code in CASES.items():
        seconds, imported_torch = time_case(code, args.repeats)
        print(f"{name:62s} {seconds:6.2f} s   torch imported: {imported_torch}", flush=True)
        rows.append(f"| {name} | {seconds:.2f} s | {'yes' if imported_torch else 'no'} |")
    if args.write:
        body = f"## Start-up\n\nFresh interpreters, median of {args.repeats}.\n\n" + "\n".join(rows)
        write_section("startup", f"python -m benchmarks.startup --repeats {args.repeats} --write", body, args.page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
