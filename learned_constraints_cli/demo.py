"""The main job, end to end: sample the unit sphere, learn it with ECoMaNN, plan the hourglass on it.

    python -m learned_constraints_cli.demo --out demo     (this is what ``make demo`` runs)

Writes into the output folder: ``sphere.npz`` (the dataset), ``sphere_ecomann.npz`` (the model),
``learned_sphere_level_sets.png`` (the paper's Fig. 1a: level sets and normals of the learned h on
the planes y = 0 and z = 0) and ``hourglass_learned_plan.png`` (Fig. 1b: the plan on the learned
sphere), and prints the figures it measured.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import ompl.util as ou

import learned_constraints as lc
from learned_constraints.data_files import write_dataset
from learned_constraints.evaluation import evaluate_projection
from learned_constraints.level_set_plot import plot_level_sets
from planners import SMPOptions, constraints_with_model, plan
from planners.plotting import plot_plan_3d
from problems import get_problem
from problems.datasets import generate_dataset, ground_truth_for


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="demo", help="output folder (created)")
    parser.add_argument("--n", type=int, default=10000, help="sphere samples (default 10000, the paper's)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    ou.setLogLevel(ou.LOG_ERROR)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    print(f"1/4 sampling {args.n} points on the unit sphere", flush=True)
    q, meta = generate_dataset("sphere", n=args.n, seed=args.seed)
    write_dataset(out / "sphere.npz", q, meta)

    print("2/4 training ECoMaNN (codim estimated from the data)", flush=True)
    started = time.perf_counter()
    model = lc.ECoMaNN(seed=args.seed).fit(q)
    training_s = time.perf_counter() - started
    model.save(out / "sphere_ecomann.npz")
    report = evaluate_projection(model, q, ground_truth_for(meta), seed=args.seed)
    print(
        f"    trained in {training_s:.0f} s, estimated l = {model.codim}; projection success "
        f"{100 * report.success_fraction:.1f} % of 1000 random points, median true error "
        f"{report.median_true_error:.4f}",
        flush=True,
    )
    plot_level_sets(model, out / "learned_sphere_level_sets.png", data=q)

    print("3/4 planning the hourglass with the learned sphere", flush=True)
    problem = get_problem("hourglass")
    constraints = constraints_with_model(problem, model)
    result = plan(problem, SMPOptions(seed=args.seed), constraints)
    print("4/4 drawing the plan", flush=True)
    plot_plan_3d(
        problem,
        result,
        out / "hourglass_learned_plan.png",
        constraints,
        title=f"hourglass on the learned sphere: length {result.path_length:.3f}",
    )
    if not result.solved:
        print(f"no plan found: stage '{result.failed_stage}' failed", file=sys.stderr)
        return 1
    print(
        f"    solved in {result.time_s:.1f} s, path length {result.path_length:.3f} "
        f"(shortest possible 7.516), largest distance from the true manifolds "
        f"{result.max_violation:.4f}",
        flush=True,
    )
    print(f"pictures: {out / 'learned_sphere_level_sets.png'}, {out / 'hourglass_learned_plan.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
