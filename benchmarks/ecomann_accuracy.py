"""ECoMaNN with its defaults on this project's datasets: training time, estimated l, projection success.

Usage::

    python -m benchmarks.ecomann_accuracy [--datasets sphere circle plane orient handover] [--seed 0]
        [--n N] [--epochs E] [--mining-rounds R] [--refinement-iterations I] [--probes 1000]
        [--json OUT] [--write]

For each dataset: generate it (``problems.datasets``), fit ``lc.ECoMaNN(seed=S)`` with the
defaults (one torch thread; on a robot's dataset with ``features`` the poses of the dataset's
sites, :func:`problems.datasets.site_features`), and run the evaluation protocol (probes uniform
in the data's bounding box, success = converged and ||h_true|| < 0.1), once with the default
projection (kept to the data's box) and once without the box. Prints one line per dataset;
``--json`` writes all figures with the seed, d, l and package versions, ``--write`` the table
into docs/results.md. ``--n``, ``--epochs``, ``--mining-rounds``, ``--refinement-iterations`` and
``--probes`` replace the defaults for a small, quick run (the test of ``--write``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import torch

import learned_constraints as lc
from benchmarks.ecomann_budget import add_budget_arguments, budget_flags, budget_phrase, chosen_budget
from benchmarks.results_page import add_write_options, write_section
from learned_constraints.atomic_files import atomic_write
from learned_constraints.checkpoints import package_versions
from learned_constraints.evaluation import evaluate_projection
from problems.datasets import generate_dataset, ground_truth_for, site_features

DEFAULT_DATASETS = ("sphere", "circle", "plane", "orient", "handover")


def run_one(name: str, seed: int, n: int | None, budget: dict, n_probes: int) -> dict:
    """Generate, fit and evaluate one dataset; returns the figures."""
    X, meta = generate_dataset(name, n=n, seed=seed, progress=False)
    features = site_features(name)
    started = time.perf_counter()
    model = lc.ECoMaNN(seed=seed, progress=False, features=features, **budget).fit(X)
    seconds = time.perf_counter() - started
    ground_truth = ground_truth_for(meta)
    report = evaluate_projection(model, X, ground_truth, n_probes=n_probes, seed=seed)
    unbounded = evaluate_projection(model, X, ground_truth, n_probes=n_probes, seed=seed, bounds=None)
    return {
        "dataset": name,
        "input": _input(features),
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


def _input(features) -> str:
    return "coordinates" if features is None else f"site poses ({', '.join(features.site_names)})"


def _table(rows: list[dict]) -> str:
    lines = [
        "| dataset | N | d | l (estimated) | input | success | median true error | training time | epochs |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        median = "-" if row["median_true_error"] is None else f"{row['median_true_error']:.1e}"
        lines.append(
            f"| {row['dataset']} | {row['n_samples']} | {row['ambient_dim']} | {row['codim_true']} "
            f"({row['codim_estimated']}) | {row['input']} | {100 * row['success_fraction']:.1f} % | {median} | "
            f"{row['train_seconds']:.0f} s | {row['epochs_run']} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--datasets", nargs="+", default=list(DEFAULT_DATASETS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n", type=int, default=None, help="points per dataset (default: the paper's)")
    add_budget_arguments(parser)
    parser.add_argument("--probes", type=int, default=1000, help="box probes per model (default 1000)")
    parser.add_argument("--json", default=None, metavar="OUT")
    add_write_options(parser)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    budget = chosen_budget(args)
    rows = []
    for name in args.datasets:
        row = run_one(name, args.seed, args.n, budget, args.probes)
        rows.append(row)
        median_error = row["median_true_error"]
        print(
            f"{name:9s} N={row['n_samples']:6d} d={row['ambient_dim']} l={row['codim_true']} "
            f"l_est={row['codim_estimated']} {row['input']} train {row['train_seconds']:7.1f} s "
            f"({row['epochs_run']} epochs, best {row['best_epoch']}, mined {row['mined_points']})  "
            f"success {100 * row['success_fraction']:5.1f} %  "
            f"median err {median_error if median_error is None else round(median_error, 4)}  "
            f"({row['split_summary']})  "
            f"projection not kept to the box: {100 * row['unbounded_success_fraction']:5.1f} % "
            f"({row['unbounded_split_summary']})",
            flush=True,
        )
    if args.json:
        with atomic_write(args.json, "w") as handle:
            json.dump({"seed": args.seed, "versions": package_versions(), "results": rows}, handle, indent=2)
    if args.write:
        body = (
            "## ECoMaNN's accuracy on the datasets\n\n"
            f"`lc.ECoMaNN(seed={args.seed})` with its defaults{budget_phrase(budget)}, one torch "
            "thread; on a robot's dataset the network sees the poses of the dataset's sites. "
            f"{args.probes} probes uniform in the data's box, projected within it; success: converged and "
            "||h_true|| < 0.1; the median true error is over the successes.\n\n" + _table(rows)
        )
        write_section("ecomann_accuracy", _command(args, budget), body, args.page)
    return 0


def _command(args: argparse.Namespace, budget: dict) -> str:
    """The command line of this run, as a user would type it (without ``--json`` and the tests' ``--page``)."""
    parts = ["python -m benchmarks.ecomann_accuracy"]
    if list(args.datasets) != list(DEFAULT_DATASETS):
        parts.append("--datasets " + " ".join(args.datasets))
    parts += [] if args.seed == 0 else [f"--seed {args.seed}"]
    parts += [] if args.n is None else [f"--n {args.n}"]
    parts += budget_flags(budget)
    parts += [] if args.probes == 1000 else [f"--probes {args.probes}"]
    return " ".join([*parts, "--write"])


if __name__ == "__main__":
    sys.exit(main())
