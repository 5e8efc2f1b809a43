"""``learned-constraints evaluate MODEL --data FILE [--no-box] [--json]``: projection success of a model.

Probes the data's bounding box, projects with the model and, when the dataset's ground truth is
known (``problems.datasets.ground_truth_for`` on the file's metadata), scores the projections; a
plain array without a known ground truth gets the learned-h statistics only.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from learned_constraints.checkpoints import load
from learned_constraints.data_files import read_points
from learned_constraints.evaluation import evaluate_projection
from learned_constraints.exceptions import UnknownName
from learned_constraints.vae.evaluation import evaluate_vae
from problems.datasets import ground_truth_for


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``evaluate`` sub-parser's description, arguments and ``run``."""
    parser.description = (
        "Project 1000 points drawn uniformly in the bounding box of FILE with MODEL (kept to the "
        "box of MODEL's training data unless --no-box); a probe succeeds when the projection converges "
        "within 0.1 of the dataset's true manifold."
    )
    parser.add_argument("model", metavar="MODEL", help="model file written by `learned-constraints train`")
    parser.add_argument("--data", required=True, metavar="FILE", help="dataset .npz, (N, d) .npy, or .csv")
    parser.add_argument("--probes", type=int, default=1000, metavar="N", help="probe points (default 1000)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the probes (default 0)")
    parser.add_argument(
        "--no-box",
        action="store_true",
        help="let projections leave the training data's bounding box (the default keeps them in it)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def ground_truth_of(meta: dict[str, Any]):
    """The dataset's true constraint, or ``None`` when the metadata names none we know."""
    if not meta:
        return None
    try:
        return ground_truth_for(meta)
    except UnknownName:
        return None


def run(args: argparse.Namespace) -> int:
    model = load(args.model)
    X, meta = read_points(args.data)
    ground_truth = ground_truth_of(meta)
    if ground_truth is not None and getattr(ground_truth, "ambient_dim", X.shape[1]) != X.shape[1]:
        ground_truth = None
    vae_report = None
    if ground_truth is not None and getattr(model, "checkpoint_kind", None) == "vae":
        vae_report = evaluate_vae(model, X, ground_truth, kind=meta.get("kind", "equality"), seed=args.seed)
    bounds = None if args.no_box else "data"
    report = evaluate_projection(model, X, ground_truth, n_probes=args.probes, seed=args.seed, bounds=bounds)
    result = {
        "model": str(args.model),
        "data": str(args.data),
        "dataset": meta.get("name"),
        "kind": getattr(model, "checkpoint_kind", None),
        "ambient_dim": model.ambient_dim,
        "codim": model.codim,
        "ground_truth": ground_truth is not None,
        "projection_box": None if args.no_box or model.domain_ is None else "training data",
        **report.to_dict(),
    }
    if vae_report is not None:
        result["vae"] = vae_report.to_dict()
    if args.json:
        sys.stdout.write(json.dumps(result) + "\n")
        return 0
    lines = [f"{args.model} on {args.data} (d={model.ambient_dim}, l={model.codim}, {report.n_probes} probes)"]
    box = "kept to the training data's box" if result["projection_box"] else "not kept to a box"
    lines.append(f"  projection:       {box}")
    lines.append(f"  converged:        {100 * report.converged_fraction:.1f} %")
    if report.success_fraction is None:
        lines.append("  success:          n/a (no known ground truth for this data)")
    else:
        lines.append(f"  success:          {100 * report.success_fraction:.1f} % (||h_true|| < {report.threshold})")
        median = "n/a" if report.median_true_error is None else f"{report.median_true_error:.3g}"
        lines.append(f"  median true error of successes: {median}")
        split = report.split_summary()
        if split is not None:
            lines.append(f"  {split}")
    lines.append(f"  learned ||h|| on the data: {report.learned_h_mean:.3g} +- {report.learned_h_std:.3g}")
    if vae_report is not None:
        lines.append(
            f"  VAE ||h_true|| of reconstructions (Exp. A): {vae_report.reconstruction_mean:.3g} +- "
            f"{vae_report.reconstruction_std:.3g}; of {vae_report.n_generated} generated (Exp. B): "
            f"{vae_report.generated_mean:.3g} +- {vae_report.generated_std:.3g}"
        )
        lines.append(
            f"  VAE coverage of the data: {100 * vae_report.coverage:.1f} %, smallest range ratio "
            f"{min(vae_report.range_ratio):.2f}{' (collapsed)' if vae_report.collapsed else ''}"
        )
    sys.stdout.write("\n".join(lines) + "\n")
    return 0
