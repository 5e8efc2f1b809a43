"""The exported C++ constraint against the Python ``lc.LearnedConstraint``, planning the same problem.

OMPL's sphere problem with a narrow passage: start (0, 0, -1), goal (0, 0, 1), both projected onto
the learned sphere; the ring |z| < 0.1 blocked except where |atan2(y, x)| < 0.15; bounds +-2;
ProjectedStateSpace + RRTConnect, a fresh SimpleSetup per solve. One learned model (an ECoMaNN of
the unit sphere, trained on first use and cached at ``--model``), planned on two ways, alternated
solve by solve in one run:

* ``cpp``: the model exported with ``learned-constraints export --format cpp`` and compiled (-O2)
  into tests/cpp/plan_sphere.cpp against the system OMPL (Debian's libompl-dev 1.5); C++ validity
  checker; one long-lived process answering one solve per request (``plan_sphere serve``);
* ``python``: ``lc.LearnedConstraint(model)`` (numba kernels) in the ompl 2.0.1 wheel, Python
  validity callable, in this process.

Both sides seed OMPL's RNG with the same value once. Per solve, both report OMPL's own
``SimpleSetup::getLastPlanComputationTime()`` (the solve, without process start or set-up, wall
clock), the process CPU time of the solve (less disturbed on a busy machine) and the number of
projections made. RRTConnect's work varies 30-fold from solve to solve (500-15 000 projections), so
medians of a few dozen solves differ by chance; the CPU time per projection (total CPU / total
projections) compares the cost of the same work. Printed: solved counts, medians, and the ratios
python / cpp.

    python benchmarks/cpp_vs_python.py [--runs 20] [--time 10] [--seed 0] [--model FILE]

Needs g++, libompl-dev and libeigen3-dev (scripts/install_cpp_deps.sh installs them as root).
"""

from __future__ import annotations

import argparse
import glob
import shutil
import subprocess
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

import learned_constraints as lc
from benchmarks.sphere_gap import BOUND, cached_learned_sphere, is_state_valid
from learned_constraints.checkpoints import package_versions
from learned_constraints.export.cpp import export_cpp

REPO = Path(__file__).resolve().parents[1]
CPP_DIR = REPO / "tests" / "cpp"
START = (0.0, 0.0, -1.0)
GOAL = (0.0, 0.0, 1.0)
CLASS_NAME = "LearnedSphereConstraint"


@dataclass(frozen=True)
class BenchmarkOptions:
    runs: int = 20
    time_limit: float = 10.0  # [s] per solve
    seed: int = 0
    n_train: int = 2000
    epochs: int = 15
    model_path: Path | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise lc.InvalidOption(f"--runs must be >= 1, got {self.runs}.")
        if not self.time_limit > 0:
            raise lc.InvalidOption(f"--time must be > 0, got {self.time_limit}.")
        if self.n_train < 100 or self.epochs < 1:
            raise lc.InvalidOption("--n-train must be >= 100 and --epochs >= 1.")


class CountingConstraint(lc.LearnedConstraint):
    """``lc.LearnedConstraint`` counting its projections (the measure of work done per solve)."""

    projections = 0

    def _project(self, x) -> bool:
        self.projections += 1
        return super()._project(x)


def learned_sphere(options: BenchmarkOptions):
    """The cached ECoMaNN of the unit sphere, trained and saved on first use."""
    path = options.model_path or Path(tempfile.gettempdir()) / "learned_constraints_bench" / (
        f"cpp_vs_python_sphere_n{options.n_train}_e{options.epochs}_seed{options.seed}.npz"
    )
    return cached_learned_sphere(
        path,
        options.n_train,
        options.seed,
        options.progress,
        codim=1,
        epochs=options.epochs,
        batch_size=32,
        patience=None,
    )


def build_cpp_planner(model, build_dir: Path) -> Path:
    """Export the model and compile tests/cpp/plan_sphere.cpp with it (-O2); returns the program."""
    compiler = shutil.which("g++") or shutil.which("c++")
    ompl = sorted(glob.glob("/usr/include/ompl-*/ompl/base/Constraint.h"))
    if compiler is None or not ompl or not Path("/usr/include/eigen3/Eigen/Core").is_file():
        raise lc.InvalidOption(
            "No C++ compiler, OMPL or Eigen headers found; run scripts/install_cpp_deps.sh as root "
            "(apt-get install g++ libompl-dev libeigen3-dev)."
        )
    export_dir = build_dir / "export"
    export_cpp(model, export_dir, class_name=CLASS_NAME)
    flags = ["-O2", "-std=c++14", f"-I{Path(ompl[-1]).parents[2]}", "-I/usr/include/eigen3"]
    units = {
        "plan_sphere.o": [str(CPP_DIR / "plan_sphere.cpp")],
        "learned_constraint.o": [
            f"-I{export_dir}",
            f'-DLC_CONSTRAINT_HEADER="{CLASS_NAME}.h"',
            f"-DLC_CONSTRAINT_CLASS={CLASS_NAME}",
            str(CPP_DIR / "learned_constraint.cpp"),
        ],
    }
    started = time.perf_counter()
    compiles = [
        subprocess.Popen(
            [compiler, *flags, "-c", *sources, "-o", str(build_dir / name)], stderr=subprocess.PIPE, text=True
        )
        for name, sources in units.items()
    ]
    for process in compiles:
        if process.wait() != 0:
            raise RuntimeError(f"compiling failed: {process.stderr.read()}")
    program = build_dir / "plan_sphere"
    subprocess.run([compiler, *(str(build_dir / name) for name in units), "-o", str(program), "-lompl"], check=True)
    print(f"C++ planner compiled in {time.perf_counter() - started:.0f} s")
    return program


Solve = tuple[bool, float, float, int]
"""(exact, OMPL's solve time [s], CPU time of the solve [s], projections made)."""


def solve_cpp(server: subprocess.Popen) -> Solve:
    """One fresh solve in the ``plan_sphere serve`` process."""
    server.stdin.write("solve\n")
    server.stdin.flush()
    words = server.stdout.readline().split()
    if words[:1] != ["solved"] or len(words) != 8:
        raise RuntimeError(f"plan_sphere serve failed ({server.poll()}): {server.stderr.read().strip()}")
    return words[1] == "1", float(words[3]), float(words[5]), int(words[7])


def solve_python(constraint: CountingConstraint, start: np.ndarray, goal: np.ndarray, time_limit: float) -> Solve:
    """One fresh RRTConnect solve with the Python constraint."""
    space, si = lc.constrained_state_space([-BOUND] * 3, [BOUND] * 3, constraint, kind="projected")
    setup = og.SimpleSetup(si)
    setup.setStateValidityChecker(is_state_valid)
    start_state, goal_state = si.allocState(), si.allocState()
    start_state.copy(start.tolist())
    goal_state.copy(goal.tolist())
    setup.setStartAndGoalStates(start_state, goal_state)
    setup.setPlanner(og.RRTConnect(si))
    constraint.projections = 0
    started = time.process_time()
    status = setup.solve(time_limit)
    cpu_seconds = time.process_time() - started
    exact = bool(status == ob.PlannerStatus.EXACT_SOLUTION)
    return exact, float(setup.getLastPlanComputationTime()), cpu_seconds, constraint.projections


def run(options: BenchmarkOptions) -> None:
    ompl_seed = options.seed + 1  # OMPL refuses 0
    ou.RNG.setSeed(ompl_seed)
    ou.setLogLevel(ou.LOG_ERROR)
    torch.set_num_threads(1)
    model = learned_sphere(options)
    constraint = CountingConstraint(model)
    start, goal = np.array(START), np.array(GOAL)
    if not (constraint.project(start) and constraint.project(goal)):
        raise lc.InvalidData("The learned sphere has no point near the poles; retrain the model.")
    results: dict[str, list[Solve]] = {"cpp": [], "python": []}
    with tempfile.TemporaryDirectory(prefix="cpp_vs_python_") as build:
        program = build_cpp_planner(model, Path(build))
        command = [str(program), "serve", str(ompl_seed), repr(options.time_limit)]
        with subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        ) as server:
            solve_cpp(server)  # warm-up on both sides (first use of the code and the allocator)
            solve_python(constraint, start, goal, options.time_limit)
            for index in range(options.runs):
                order = ("cpp", "python") if index % 2 == 0 else ("python", "cpp")
                for name in order:
                    if name == "cpp":
                        results[name].append(solve_cpp(server))
                    else:
                        results[name].append(solve_python(constraint, start, goal, options.time_limit))
                if options.progress:
                    print(f"\rrun {index + 1}/{options.runs}", end="", file=sys.stderr, flush=True)
            server.stdin.close()
    if options.progress:
        print(file=sys.stderr)
    report(options, model, results)


def report(options: BenchmarkOptions, model, results: dict[str, list[Solve]]) -> None:
    versions = package_versions()
    print(
        f"\nsphere with a gap, seed {options.seed}, d={model.ambient_dim}, l={model.codim}, ProjectedStateSpace + "
        f"RRTConnect, {options.time_limit:g} s limit, {options.runs} solves each, alternated; "
        + ", ".join(f"{name} {version}" for name, version in versions.items())
    )
    table = {name: np.array([run[1:] for run in runs], dtype=np.float64) for name, runs in results.items()}
    medians = {}
    for name, label in (
        ("cpp", "exported C++ header (OMPL 1.5.2, C++ validity)"),
        ("python", "lc.LearnedConstraint (ompl 2.0.1 wheel, Python validity)"),
    ):
        wall, cpu, projections = table[name].T
        per_projection = cpu.sum() / projections.sum() * 1e6
        medians[name] = (np.median(wall), np.median(cpu), per_projection)
        print(
            f"  {name:<7} {label}\n          solved {sum(run[0] for run in results[name])}/{len(wall)}, "
            f"median solve {np.median(wall):.4f} s (quartiles {np.quantile(wall, 0.25):.4f}-"
            f"{np.quantile(wall, 0.75):.4f}), median CPU {np.median(cpu):.4f} s, median "
            f"{np.median(projections):.0f} projections, {per_projection:.2f} us CPU per projection"
        )
    cpp, python = medians["cpp"], medians["python"]
    print(
        f"  ratio python / cpp: median solve time {python[0] / cpp[0]:.2f}x, median CPU time "
        f"{python[1] / cpp[1]:.2f}x, CPU per projection (work-normalised) {python[2] / cpp[2]:.2f}x"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=20, help="solves per side")
    parser.add_argument("--time", type=float, default=10.0, help="time limit per solve [s]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-train", type=int, default=2000, help="sphere samples to train ECoMaNN on")
    parser.add_argument("--epochs", type=int, default=15, help="ECoMaNN training epochs")
    parser.add_argument("--model", type=Path, default=None, help="cache file of the learned sphere")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        options = BenchmarkOptions(
            runs=args.runs,
            time_limit=args.time,
            seed=args.seed,
            n_train=args.n_train,
            epochs=args.epochs,
            model_path=args.model,
            progress=not args.no_progress,
        )
        run(options)
    except lc.LearnedConstraintsError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
