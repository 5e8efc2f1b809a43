"""How exact a learned constraint is, and whether OMPL's sphere demo solves with one swapped in.

Trains ECoMaNN with the defaults (seed 0) on the sphere (10000 points), the circle, the plane
arm and a torus in R^3 (R = 1, r = 0.4, 3000 points; no default of the project was chosen on it).
Each model is scored on fresh points of its true manifold, drawn as its data was: ||h|| there is
what OMPL compares with its tolerance (1e-4 by default). Two trainings run at a time.

Then the conditions of OMPL's ``demos/ConstrainedPlanningSphere.py``: start (0, 0, -1), goal
(0, 0, 1) as given (not projected), the constraint's default tolerance, three walls each with a
slot, RRTConnect with 5 s, on the projected, atlas and tangent-bundle spaces; the analytic
sphere (the demo's constraint, ||x|| - 1) beside the learned one.

    python -m benchmarks.exact_constraints [--runs 10] [--epochs E] [--models DIR] [--write]
        [--n N] [--mining-rounds R] [--refinement-iterations I] [--probes 1000] [--demo-time 5] [--workers 2]

``--models DIR`` keeps the trained models there, and a later run with the same folder plans with
them instead of training again. The options of the second line make a small, quick run (the test
of ``--write``): N points per manifold for training and for scoring (default: each dataset's N, the
torus 3000), ECoMaNN's mining rounds and refinement iterations (default: ECoMaNN's), box probes per
model, the demo's planning time [s] and the trainings run at a time.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import ompl.util as ou

import learned_constraints as lc
from benchmarks.results_page import add_write_options, write_section
from learned_constraints.evaluation import evaluate_projection
from problems.datasets import generate_dataset, ground_truth_for
from problems.ompl_sphere_demo import SPACES, DemoRun, SphereConstraint, solve_sphere_demo

TORUS_RADII = (1.0, 0.4)
DEMO_TIME = 5.0
"""The demo's default planning time [s]."""


class Torus:
    """The torus about the z axis, ||(sqrt(x^2 + y^2) - R, z)|| - r, with a sampler."""

    def h(self, X: np.ndarray) -> np.ndarray:
        major, minor = TORUS_RADII
        return (np.hypot(np.hypot(X[:, 0], X[:, 1]) - major, X[:, 2]) - minor)[:, None]

    @staticmethod
    def sample(n: int, seed: int) -> np.ndarray:
        major, minor = TORUS_RADII
        u, v = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, (2, n))
        ring = major + minor * np.cos(v)
        return np.stack([ring * np.cos(u), ring * np.sin(u), minor * np.sin(v)], axis=1)


def _dataset(name: str, seed: int, n: int | None = None) -> tuple[np.ndarray, object]:
    """n points of the named manifold (``None``: N as the project generates them) and its true constraint."""
    if name == "torus":
        return Torus.sample(3000 if n is None else n, seed), Torus()
    X, meta = generate_dataset(name, n, seed=seed, progress=False)
    return X, ground_truth_for(meta)


def _train(name: str, options: dict, folder: str, n: int | None) -> tuple[str, str, float]:
    """Train on the seed-0 data, or load the model a run before kept; returns (name, model path, wall time [s])."""
    path = str(Path(folder) / f"{name}.npz")
    if Path(path).exists():
        return name, path, lc.load(path).training_seconds_
    X, _ = _dataset(name, seed=0, n=n)
    started = time.perf_counter()
    model = lc.ECoMaNN(seed=0, progress=False, **options).fit(X)
    seconds = time.perf_counter() - started
    model.save(path)
    return name, path, seconds


def _accuracy_rows(paths: dict[str, str], seconds: dict[str, float], n: int | None, probes: int) -> list[str]:
    rows = [
        "| manifold | N | trained in | refinement | learned ||h|| on the true manifold: median | 99th percentile "
        "| largest | projection success | median true error |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, path in paths.items():
        model = lc.load(path)
        truth_points, truth = _dataset(name, seed=1, n=n)
        values = np.linalg.norm(model.h(truth_points), axis=1)
        training_points, _ = _dataset(name, seed=0, n=n)
        report = evaluate_projection(model, training_points, truth, n_probes=probes, seed=1)
        refinement = model.refinement_
        refined = "-" if refinement is None else f"{refinement.iterations} it., {refinement.seconds:.0f} s"
        median_true = "-" if report.median_true_error is None else f"{report.median_true_error:.1e}"
        rows.append(
            f"| {name} | {model.n_samples_} | {seconds[name]:.0f} s | {refined} | {np.median(values):.1e} "
            f"| {np.percentile(values, 99):.1e} | {values.max():.1e} | {100 * report.success_fraction:.1f} % "
            f"| {median_true} |"
        )
        print(rows[-1], flush=True)
    return rows


def _demo_run(constraint, space_name: str, demo_time: float, seed: int = 0) -> DemoRun | None:
    """One solve of the demo; ``None`` where the learned constraint raised, inside the solve, on a state
    with NaN or inf (OMPL's charts of a model far off the demo's start and goal give such states)."""
    try:
        return solve_sphere_demo(constraint, space_name, demo_time, seed)
    except lc.LearnedConstraintsError:
        return None


def _demo_rows(sphere_model: str, runs: int, demo_time: float) -> list[str]:
    ou.setLogLevel(ou.LOG_NONE)
    rows = [
        "| space | analytic: exact | passes check() | median time | learned: exact | passes check() | median time |",
        "|---|---|---|---|---|---|---|",
    ]
    learned = lc.LearnedConstraint(lc.load(sphere_model))
    _demo_run(learned, "PJ", demo_time)  # compiles the learned network once, outside the timings
    for space_name in SPACES:
        cells = []
        for constraint in (SphereConstraint(), learned):
            results = [_demo_run(constraint, space_name, demo_time, seed) for seed in range(runs)]
            solved = [run for run in results if run is not None]
            exact, checked = sum(run.exact for run in solved), sum(run.checked for run in solved)
            raised = f" ({len(results) - len(solved)} raised)" if len(solved) < len(results) else ""
            median = f"{np.median([run.seconds for run in solved]):.2f} s" if solved else "-"
            cells += [f"{exact}/{runs}{raised}", f"{checked}/{runs}", median]
        rows.append(f"| {space_name} | " + " | ".join(cells) + " |")
        print(rows[-1], flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=10, help="demo runs per space and constraint (default 10)")
    parser.add_argument("--epochs", type=int, default=None, help="training epochs (default: ECoMaNN's)")
    parser.add_argument("--models", type=Path, default=None, metavar="DIR", help="keep (and reuse) the models here")
    parser.add_argument("--n", type=int, default=None, help="points per manifold (default: each dataset's N)")
    parser.add_argument("--mining-rounds", type=int, default=None, help="mining rounds (default: ECoMaNN's)")
    parser.add_argument(
        "--refinement-iterations", type=int, default=None, help="zero-set refinement iterations (default: ECoMaNN's)"
    )
    parser.add_argument("--probes", type=int, default=1000, help="box probes per model (default 1000)")
    parser.add_argument(
        "--demo-time", type=float, default=DEMO_TIME, help=f"the demo's planning time [s] (default {DEMO_TIME:g})"
    )
    parser.add_argument("--workers", type=int, default=2, help="trainings at a time (default 2)")
    add_write_options(parser)
    args = parser.parse_args(argv)
    names = ["sphere", "torus", "circle", "plane"]
    training = dict(
        epochs=args.epochs, mining_rounds=args.mining_rounds, refinement_iterations=args.refinement_iterations
    )
    training = {name: value for name, value in training.items() if value is not None}  # ECoMaNN's defaults otherwise
    with tempfile.TemporaryDirectory() as scratch:
        folder = str(args.models or scratch)
        Path(folder).mkdir(parents=True, exist_ok=True)
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            trained = list(pool.map(_train, names, *([value] * len(names) for value in (training, folder, args.n))))
        paths = {name: path for name, path, _ in trained}
        seconds = {name: wall for name, _, wall in trained}
        accuracy = _accuracy_rows(paths, seconds, args.n, args.probes)
        demo = _demo_rows(paths["sphere"], args.runs, args.demo_time)
    if args.write:
        budget = ", ".join(f"{value} {name.replace('_', ' ')}" for name, value in training.items())
        budget = budget or "the default training"
        at_a_time = {1: "one training", 2: "two trainings"}.get(args.workers, f"{args.workers} trainings")
        fresh = (
            "10000 fresh points of the true manifold (the torus: 3000)" if args.n is None else f"{args.n} fresh points"
        )
        body = (
            "## Learned constraints exact to OMPL's tolerance\n\n"
            f"ECoMaNN, seed 0, {budget} ({at_a_time} at a time on the machine's cores). ||h|| of the "
            f"learned model at {fresh}, drawn as the training data was; OMPL's default tolerance is 1e-4. "
            f"Projection success and median true error: {args.probes} box probes (the authors' protocol).\n\n"
            + "\n".join(accuracy)
            + "\n\nOMPL's sphere demo (`demos/ConstrainedPlanningSphere.py`), its conditions re-posed: start "
            "(0, 0, -1) and goal (0, 0, 1) as given, the default tolerance, its three slotted walls, "
            f"RRTConnect, {args.demo_time:g} s; {args.runs} runs (OMPL seeds 0-{args.runs - 1}) per space. Exact: an "
            "exact solution, what the demo reports as solved; passes check(): its path also passes `check()`, "
            "which re-checks every motion (the demo only warns when it does not; an atlas motion re-traced from "
            "one end can differ from the one the planner built). The learned constraint is the sphere model above.\n\n"
            + "\n".join(demo)
        )
        if any(" raised)" in row for row in demo):
            body += "\n\nRaised: runs in which OMPL handed the learned constraint a state with NaN or inf (refused)."
        defaults = {"runs": 10, "n": None, "probes": 1000, "demo_time": DEMO_TIME, "workers": 2}
        options = [f" --{name.replace('_', '-')} {value}" for name, value in training.items()]
        options += [f" --{name.replace('_', '-')} {getattr(args, name):g}" for name, default in defaults.items()
                    if getattr(args, name) != default]  # fmt: skip
        command = "python -m benchmarks.exact_constraints" + "".join(options) + " --write"
        write_section("exact_constraints", command, body, args.page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
