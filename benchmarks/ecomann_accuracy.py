"""ECoMaNN with its defaults on this project's datasets: training time, estimated l, projection success.

Usage::

    python -m benchmarks.ecomann_accuracy [--datasets sphere circle plane orient handover] [--seed 0]
        [--n N] [--json OUT]

For each dataset: generate it (``problems.datasets``), fit ``lc.ECoMaNN(seed=S)`` with the
defaults (one torch thread), and run the evaluation protocol (1000 probes uniform in the data's
bounding box, success = converged and ||h_true|| < 0.1), once with the default projection (kept
to the data's box) and once without the box. Prints one line per dataset and, with
``--json``, writes all figures with the seed, d, l and package versions.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import learned_constraints as lc
from learned_constraints.atomic_files import atomic_write
from learned_constraints.checkpoints import package_versions
from learned_constraints.evaluation import evaluate_projection
from problems.datasets import generate_dataset, ground_truth_for

DEFAULT_DATASETS = ("sphere", "circle", "plane", "orient", "handover")


def run_one(name: str, seed: int, n: int | None) -> dict:
    """Generate, fit and evaluate one dataset; returns the figures."""
    X, meta = generate_dataset(name, n=n, seed=seed, progress=False)
    started = time.perf_counter()
    model = lc.ECoMaNN(seed=seed, progress=False).fit(X)
    seconds = time.perf_counter() - started
    ground_truth = ground_truth_for(meta)
    report = evaluate_projection(model, X, ground_truth, seed=seed)
    unbounded = evaluate_projection(model, X, ground_truth, seed=seed, bounds=None)
    return {
        "dataset": name,
        "n_samples": int(X.shape[0]),
        "ambient_dim": int(X.shape[1]),
        "codim_true": int(meta["codim"]),
        "codim_estimated": int(model.codim),
        "epsilon": model.epsilon_,
        "n_levels": model.n_levels_,
        "epochs_run": len(model.history_),
        "mined_points": list(model.mined_points_),
        "best_epoch": model.best_epoch_,
        "train_seconds": seconds,
        **report.to_dict(),
        "split_summary": report.split_summary(),
        "unbounded_success_fraction": unbounded.success_fraction,
        "unbounded_split_summary": unbounded.split_summary(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--datasets", nargs="+", default=list(DEFAULT_DATASETS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n", type=int, default=None, help="points per dataset (default: the paper's)")
    parser.add_argument("--json", default=None, metavar="OUT")
    args = parser.parse_args(argv)
    rows = []
    for name in args.datasets:
        row = run_one(name, args.seed, args.n)
        rows.append(row)
        median_error = row["median_true_error"]
        print(
            f"{name:9s} N={row['n_samples']:6d} d={row['ambient_dim']} l={row['codim_true']} "
            f"l_est={row['codim_estimated']} train {row['train_seconds']:7.1f} s "
            f"({row['epochs_run']} epochs, best {row['best_epoch']}, mined {row['mined_points']})  "
            f"success {100 * row['success_fraction']:5.1f} %  "
            f"median err {median_error if median_error is None else round(median_error, 4)}  "
            f"({row['split_summary']})  "
            f"projection not kept to the box: {100 * row['unbounded_success_fraction']:5.1f} % "
            f"({row['unbounded_split_summary']})  "
            f"learned |h| {row['learned_h_mean']:.4f} +- {row['learned_h_std']:.4f}",
            flush=True,
        )
    if args.json:
        with atomic_write(args.json, "w") as handle:
            json.dump({"seed": args.seed, "versions": package_versions(), "results": rows}, handle, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
