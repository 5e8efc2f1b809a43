"""``learned-constraints plan PROBLEM|TASK.toml``: sequential manifold planning on analytic or learned manifolds."""

from __future__ import annotations

import argparse
import json
import sys

import ompl.util as ou

from learned_constraints.atomic_files import check_writable_destination
from learned_constraints.exceptions import InvalidOption
from planners.learned_stages import constraints_with_model
from planners.ompl_setup import PLANNERS
from planners.options import SMPOptions
from planners.smp import plan
from problems.registry import get_problem


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``plan`` sub-parser's description, arguments and ``run``."""
    parser.description = (
        "Plan PROBLEM with sequential manifold planning. Exit 0: solved; 1: no plan found; 2: bad input."
    )
    parser.add_argument(
        "problem", help="problem name, e.g. hourglass, hourglass-obstacles, or a task file TASK.toml (your own robot)"
    )
    parser.add_argument(
        "--constraint",
        default="analytic",
        help="'analytic' (default) or a model file: it replaces the problem's learnable manifold "
        "(a task file names each stage's constraint itself)",
    )
    parser.add_argument(
        "--planner",
        default=SMPOptions.planner,
        help=f"{', '.join(PLANNERS)} (default {SMPOptions.planner}: see docs/methods.md)",
    )
    parser.add_argument("--time", type=float, default=60.0, help="time cap for the whole plan [s] (default 60)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument("--plot", metavar="PNG", help="write a picture of the plan")
    parser.add_argument(
        "--project-endpoints",
        action="store_true",
        help="project a start or goal that a learned first or last stage misses onto it (default: refuse)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    ou.setLogLevel(ou.LOG_ERROR)
    options = SMPOptions(
        planner=args.planner, time_limit=args.time, seed=args.seed, project_endpoints=args.project_endpoints
    )
    is_task = args.problem.endswith(".toml")
    if is_task and args.constraint != "analytic":
        raise InvalidOption("A task file names each stage's constraint itself: drop --constraint.")
    if is_task:
        # Deferred, measured: task files load learned models (numba), which an analytic plan must not
        # wait for (benchmarks/startup.py times its start).
        from problems.task_file import load_task

        problem = load_task(args.problem)
    else:
        problem = get_problem(args.problem)
    if args.plot:
        check_writable_destination(args.plot)
    constraints = None if args.constraint == "analytic" else constraints_with_model(problem, args.constraint)
    result = plan(problem, options, constraints)
    for warning in result.warnings:
        sys.stderr.write(f"warning: {warning}\n")
    if args.plot:
        _plot(problem, result, constraints, args.plot)
    if args.json:
        labels = _constraint_labels(problem, constraints, args.constraint, is_task)
        payload = {
            "problem": problem.name,
            "constraint": labels if is_task else args.constraint,
            "seed": args.seed,
            **result.to_dict(),
        }
        for stage, label in zip(payload["stages"], labels):
            stage["constraint"] = label
        sys.stdout.write(json.dumps(payload) + "\n")
    elif result.solved:
        sys.stdout.write(
            f"{problem.name}: solved in {result.time_s:.2f} s, path length {result.path_length:.3f}, "
            f"{_violations(result)}\n"
        )
        for stage in result.stages:
            sys.stdout.write(
                f"  {stage.name}: {stage.path_length:.3f} long, {stage.time_s:.2f} s, "
                f"{stage.n_solves} solve(s), {_violations(stage)}\n"
            )
    else:
        sys.stdout.write(f"{problem.name}: no plan found; stage '{result.failed_stage}' found no path.\n")
    return 0 if result.solved else 1


def _constraint_labels(problem, constraints, constraint_option: str, is_task: bool) -> list[str]:
    """What each stage planned on: ``"none"`` (free motion), its model file, or ``"analytic"``."""
    planned = constraints if constraints is not None else problem.stage_constraints()
    labels = []
    for index, constraint in enumerate(planned):
        if constraint is None:
            labels.append("none")
        elif is_task:
            labels.append(getattr(constraint, "model_file", None) or "learned")
        elif constraints is not None and index == problem.learnable:
            labels.append(constraint_option)
        else:
            labels.append("analytic")
    return labels


def _violations(result) -> str:
    """The ground-truth violation where there is a ground truth, and the planning constraint's own."""
    parts = []
    if result.max_violation == result.max_violation:  # not NaN
        parts.append(f"max ground-truth violation {result.max_violation:.2e}")
    if result.max_model_violation == result.max_model_violation:
        parts.append(f"max ||h|| of its constraint {result.max_model_violation:.2e}")
    return ", ".join(parts) or "free motion"


def _plot(problem, result, constraints, out: str) -> None:
    if problem.plot is not None:
        problem.plot(problem, result, out)
        return
    # Deferred, measured: matplotlib, which a plan without --plot must not wait for
    # (benchmarks/startup.py times an analytic plan's start).
    from planners.plotting import plot_plan_3d

    plot_plan_3d(problem, result, out, constraints)
