"""SMP on the hourglass problems, many seeds, each plan in its own process through the CLI.

Prints, per problem: success count, median planning time and path length (along the interpolated
path, on the surfaces), the largest distance of any path point from its nearest manifold, the
largest step between consecutive points, and (with obstacles) the smallest clearance.

    python benchmarks/smp_hourglass.py [--seeds 10] [--constraint analytic|MODEL]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np

from problems.registry import get_problem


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--constraint", default="analytic")
    parser.add_argument("--problem", action="append", default=None)
    args = parser.parse_args()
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


if __name__ == "__main__":
    main()
