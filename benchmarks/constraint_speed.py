"""How fast does OMPL plan with a learned constraint, compared with the analytic one in numpy?

OMPL's sphere problem with a narrow passage: start (0, 0, -1), goal (0, 0, 1) on the unit sphere,
the band |z| < 0.1 blocked except where |atan2(y, x)| < 0.15, bounds +-2, a Python validity
callable; ProjectedStateSpace + RRTConnect, a fresh SimpleSetup per run. The constraint paths,
alternated run by run in one process:

* ``analytic``: ``problems.analytic.Sphere`` (function and Jacobian in numpy, as OMPL's demos);
* ``compiled``: ``lc.LearnedConstraint(model)`` (numba, cached J, one-callback Newton ``project``);
* ``compiled-no-project``: the same without the ``project`` override (OMPL's C++ Newton calls
  ``function``/``jacobian`` once per step);
* ``autograd``: ``lc.LearnedConstraint(model, evaluation="autograd")`` (torch).

The learned sphere is an ECoMaNN fitted on sphere samples, trained on first use and cached at
``--model``. Printed per path: callbacks/s (``function`` callbacks driven from C++, and
projections of off-manifold points), successes, median solve time, the largest distance of the
interpolated path points from the true sphere, and the ratios to ``analytic``.

    python benchmarks/constraint_speed.py [--runs 30] [--autograd-runs 5] [--model FILE] [--out JSON]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou
import torch
from tqdm import tqdm

import learned_constraints as lc
from benchmarks.sphere_gap import BOUND, cached_learned_sphere, is_state_valid
from learned_constraints.atomic_files import atomic_write
from learned_constraints.checkpoints import package_versions
from problems.analytic import Sphere

START = (0.0, 0.0, -1.0)
GOAL = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class BenchmarkOptions:
    """Settings of one benchmark run (see ``--help``); paths alternate within every run index."""

    runs: int = 30
    autograd_runs: int = 5
    time_limit: float = 5.0  # [s] per solve
    n_train: int = 5000
    seed: int = 0
    model_path: Path | None = None
    out: Path | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if self.runs < 1 or self.autograd_runs < 0:
            raise lc.InvalidOption("--runs must be >= 1 and --autograd-runs >= 0.")
        if not self.time_limit > 0:
            raise lc.InvalidOption(f"--time must be > 0, got {self.time_limit}.")


def learned_sphere(options: BenchmarkOptions):
    """The cached ECoMaNN of the unit sphere, trained and saved on first use."""
    path = options.model_path or Path(tempfile.gettempdir()) / "learned_constraints_bench" / (
        f"learned_sphere_ecomann_n{options.n_train}_seed{options.seed}.npz"
    )
    return cached_learned_sphere(path, options.n_train, options.seed, options.progress)


def callback_rates(constraint, n_calls: int) -> tuple[float, float]:
    """(function callbacks/s, projections/s), both driven from C++ through OMPL's entry points."""
    space, si = lc.constrained_state_space([-BOUND] * 3, [BOUND] * 3, constraint, kind="projected")
    a, b, state = si.allocState(), si.allocState(), si.allocState()
    a.copy([0.3, -0.2, 0.9])
    b.copy([0.1, 0.6, -0.7])
    started = time.perf_counter()
    for _ in range(n_calls // 2):  # alternating states: every call evaluates afresh
        constraint.isSatisfied(a)
        constraint.isSatisfied(b)
    function_rate = n_calls / (time.perf_counter() - started)
    starts = np.random.default_rng(1).uniform(-1.5, 1.5, (n_calls // 10, 3))
    starts = [point.tolist() for point in starts if np.linalg.norm(point) > 0.5]
    started = time.perf_counter()
    for point in starts:  # OMPL's project(state): C++ Newton, or our one-callback override
        state.copy(point)
        constraint.project(state)
    projection_rate = len(starts) / (time.perf_counter() - started)
    return function_rate, projection_rate


def project_endpoints(constraint) -> tuple[list[float], list[float]]:
    """START and GOAL projected onto the constraint's zero set (OMPL wants them on the manifold)."""
    projected = []
    for point in (START, GOAL):
        x = np.array(point)
        if not constraint.project(x):
            raise lc.InvalidData(f"{point} could not be projected onto {constraint!r}; retrain the model.")
        projected.append(x.tolist())
    return projected[0], projected[1]


def solve_once(constraint, endpoints, time_limit: float) -> tuple[bool, float, float]:
    """One fresh RRTConnect solve; returns (exact, wall time [s], max ||q| - 1| on the path)."""
    space, si = lc.constrained_state_space([-BOUND] * 3, [BOUND] * 3, constraint, kind="projected")
    setup = og.SimpleSetup(si)
    setup.setStateValidityChecker(is_state_valid)
    start, goal = si.allocState(), si.allocState()
    start.copy(endpoints[0])
    goal.copy(endpoints[1])
    setup.setStartAndGoalStates(start, goal, 1e-3)
    setup.setPlanner(og.RRTConnect(si))
    started = time.perf_counter()
    status = setup.solve(time_limit)
    elapsed = time.perf_counter() - started
    exact = bool(status == ob.PlannerStatus.EXACT_SOLUTION)
    error = float("nan")
    if exact:
        path = setup.getSolutionPath()
        path.interpolate()
        points = np.array([[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())])
        error = float(np.abs(np.linalg.norm(points, axis=1) - 1.0).max())
    return exact, elapsed, error


def run(options: BenchmarkOptions) -> None:
    ou.RNG.setSeed(options.seed + 1)  # OMPL refuses seed 0
    ou.setLogLevel(ou.LOG_ERROR)
    torch.set_num_threads(1)
    model = learned_sphere(options)
    started = time.perf_counter()
    constraints = {
        "analytic": Sphere(),
        "compiled": lc.LearnedConstraint(model),
        "compiled-no-project": lc.LearnedConstraint(model, project_override=False),
        "autograd": lc.LearnedConstraint(model, evaluation="autograd"),
    }
    print(f"constraints built (numba compilation included) in {time.perf_counter() - started:.1f} s")
    endpoints = {name: project_endpoints(c) for name, c in constraints.items()}
    moved = max(np.linalg.norm(np.subtract(endpoints["compiled"], (START, GOAL)), axis=1))
    print(f"start and goal projected onto each constraint's manifold (the learned one moves them by {moved:.1e})")
    rates = {name: callback_rates(c, 4000 if name == "autograd" else 40000) for name, c in constraints.items()}
    results = {name: [] for name in constraints}
    names = list(constraints)
    for run_index in tqdm(range(options.runs), desc="runs", disable=not options.progress, file=sys.stderr):
        order = names[run_index % len(names) :] + names[: run_index % len(names)]
        for name in order:
            if name == "autograd" and run_index >= options.autograd_runs:
                continue
            results[name].append(solve_once(constraints[name], endpoints[name], options.time_limit))
    report(options, model, rates, results)
    if options.out is not None:
        save_results(options, rates, results)


def save_results(options: BenchmarkOptions, rates, results) -> None:
    """Every run as JSON, with the seed, d, l and package versions."""
    payload = {
        "benchmark": "constraint_speed",
        "seed": options.seed,
        "ambient_dim": 3,
        "codim": 1,
        "planner": "RRTConnect",
        "time_limit_s": options.time_limit,
        "versions": package_versions(),
        "paths": {
            name: {
                "function_callbacks_per_s": rates[name][0],
                "projections_per_s": rates[name][1],
                "runs": [
                    {"exact": ok, "time_s": t, "max_sphere_error": None if np.isnan(e) else e} for ok, t, e in runs
                ],
            }
            for name, runs in results.items()
        },
    }
    with atomic_write(options.out, "w") as handle:
        json.dump(payload, handle, indent=1)
    print(f"results written to {options.out}")


def report(options: BenchmarkOptions, model, rates, results) -> None:
    versions = package_versions()
    print(
        f"\nseed {options.seed}, d=3, l=1, RRTConnect, {options.time_limit:g} s limit, "
        f"model {type(model).__name__}; " + ", ".join(f"{k} {v}" for k, v in versions.items())
    )
    base_time = np.median([t for ok, t, _ in results["analytic"]])
    base_f, base_p = rates["analytic"]
    header = (
        f"{'path':<20}{'f calls/s':>11}{'proj/s':>9}{'solved':>9}{'median s':>10}"
        f"{'max |q|-1':>11}{'time/analytic':>15}{'f/s ratio':>11}{'proj/s ratio':>14}"
    )
    print(header)
    print("-" * len(header))
    for name, runs in results.items():
        if not runs:
            continue
        exact = [ok for ok, _, _ in runs]
        median_time = float(np.median([t for _, t, _ in runs]))
        errors = [e for ok, _, e in runs if ok]
        max_error = max(errors) if errors else float("nan")
        f_rate, p_rate = rates[name]
        print(
            f"{name:<20}{f_rate:>11.0f}{p_rate:>9.0f}{sum(exact):>5}/{len(runs):<3}{median_time:>10.4f}"
            f"{max_error:>11.2e}{median_time / base_time:>14.2f}x{f_rate / base_f:>10.2f}x{p_rate / base_p:>13.2f}x"
        )
    compiled = results["compiled"]
    passed = (
        all(ok for ok, _, _ in compiled)
        and np.median([t for _, t, _ in compiled]) <= base_time
        and max(e for _, _, e in compiled) <= 1e-2
    )
    print(
        f"\nacceptance (compiled solves every run, median time <= analytic, paths within 1e-2 of the "
        f"sphere): {'met' if passed else 'NOT met'}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=30, help="solves per constraint path")
    parser.add_argument("--autograd-runs", type=int, default=5, help="solves of the (slow) autograd path")
    parser.add_argument("--time", type=float, default=5.0, help="time limit per solve [s]")
    parser.add_argument("--n-train", type=int, default=5000, help="sphere samples to train ECoMaNN on")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", type=Path, default=None, help="cache file of the learned sphere")
    parser.add_argument("--out", type=Path, default=None, help="write every run as JSON here")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        options = BenchmarkOptions(
            runs=args.runs,
            autograd_runs=args.autograd_runs,
            time_limit=args.time,
            n_train=args.n_train,
            seed=args.seed,
            model_path=args.model,
            out=args.out,
            progress=not args.no_progress,
        )
        run(options)
    except lc.LearnedConstraintsError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
