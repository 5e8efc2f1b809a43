"""SMP on the hourglass problems, many seeds, each plan in its own process through the CLI.

Prints, per problem: success count, median planning time and path length (along the interpolated
path, on the surfaces), the largest distance of any path point from its nearest manifold, the
largest step between consecutive points, and (with obstacles) the smallest clearance.

    python -m benchmarks.smp_hourglass [--seeds 10] [--constraint analytic|MODEL] [--write]

``--write`` also puts the table into ``docs/results.md`` (one section per constraint).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from benchmarks.results_page import add_write_options, write_section
from planners import SMPOptions
from problems.registry import get_problem

PLANNER = SMPOptions().planner


def run_plan(problem: str, seed: int, constraint: str) -> dict:
    command = [
        sys.executable,
        "-m",
        "learned_constraints",
        "plan",
        problem,
        "--seed",
        str(seed),
        "--constraint",
        constraint,
        "--planner",
        PLANNER,
        "--json",
    ]
    completed = subprocess.run(command, capture_output=True, text=True)
    if completed.returncode not in (0, 1) or not completed.stdout.strip():
        raise RuntimeError(f"plan {problem} --seed {seed} failed ({completed.returncode}): {completed.stderr}")
    return json.loads(completed.stdout)


def clearance(problem, path: np.ndarray) -> float:
    """Smallest distance from path points to any obstacle box surface, minus the point radius."""
    factory = problem.validity[0]
    if not factory.obstacles:
        return float("inf")
    gaps = []
    for box in factory.obstacles:
        offset = np.maximum(np.abs(path - np.asarray(box.center)) - np.asarray(box.half_size), 0.0)
        gaps.append(np.linalg.norm(offset, axis=1))
    return float(np.min(gaps) - factory.radius)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--constraint", default="analytic")
    parser.add_argument("--problem", action="append", default=None)
    add_write_options(parser)
    args = parser.parse_args(argv)
    table = [
        "| problem | solved | median time | median length | largest distance from the manifolds | least clearance |",
        "|---|---|---|---|---|---|",
    ]
    for name in args.problem or ["hourglass", "hourglass-obstacles"]:
        problem = get_problem(name)
        rows = []
        for seed in range(args.seeds):
            result = run_plan(name, seed, args.constraint)
            row = {"seed": seed, "solved": result["solved"], "time_s": result["time_s"]}
            if result["solved"]:
                path = np.array(result["path"])
                errors = np.min([m.error(path) for m in problem.manifolds], axis=0)
                row.update(
                    length=result["path_length"],
                    off_manifold=float(errors.max()),
                    max_step=float(np.linalg.norm(np.diff(path, axis=0), axis=1).max()),
                    endpoint_error=float(
                        max(np.linalg.norm(path[0] - problem.start), np.linalg.norm(path[-1] - problem.goal))
                    ),
                    clearance=clearance(problem, path),
                )
            rows.append(row)
            print(json.dumps(row), flush=True)
        solved = [r for r in rows if r["solved"]]
        print(
            f"{name} [{args.constraint}]: solved {len(solved)}/{len(rows)}; "
            f"median time {np.median([r['time_s'] for r in rows]):.2f} s; "
            f"median length {np.median([r['length'] for r in solved]):.3f}; "
            f"max off-manifold {max(r['off_manifold'] for r in solved):.2e}; "
            f"max step {max(r['max_step'] for r in solved):.3f}; "
            f"max endpoint error {max(r['endpoint_error'] for r in solved):.1e}; "
            f"min clearance {min(r['clearance'] for r in solved):.3f}",
            flush=True,
        )
        table.append(
            f"| {name} | {len(solved)}/{len(rows)} | {np.median([r['time_s'] for r in rows]):.2f} s | "
            f"{np.median([r['length'] for r in solved]):.3f} | {max(r['off_manifold'] for r in solved):.1e} | "
            f"{min(r['clearance'] for r in solved):.3f} |"
        )
    if args.write:
        label = "analytic" if args.constraint == "analytic" else Path(args.constraint).name
        body = (
            f"## Sequential manifold planning: the hourglass, {label} constraints\n\n"
            f"Seeds 0-{args.seeds - 1}, the default planner ({PLANNER}, transitions slid), "
            "each plan a fresh `learned-constraints plan` "
            "process (its time is the plan's own, without start-up).\n\n" + "\n".join(table)
        )
        problems = "".join(f" --problem {name}" for name in args.problem or [])
        command = f"python -m benchmarks.smp_hourglass --seeds {args.seeds} --constraint {args.constraint}{problems}"
        write_section(f"smp_hourglass_{label}", f"{command} --write", body, args.page)


if __name__ == "__main__":
    main()
