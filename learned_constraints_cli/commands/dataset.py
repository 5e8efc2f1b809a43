"""``learned-constraints dataset NAME --out FILE``: generate one of the paper's datasets."""

from __future__ import annotations

import argparse
import sys
import time

from learned_constraints.atomic_files import check_writable_destination
from learned_constraints.exceptions import InvalidOption
from problems.dataset_catalog import DATASETS, dataset_info
from problems.datasets import generate_dataset, write_generated_dataset


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``dataset`` sub-parser's description, arguments and ``run``."""
    parser.description = (
        "Sample configurations, project them onto the constraint, reject collisions and "
        "joint-limit violations, and write FILE (.npz with q (N, d) and a JSON meta)."
    )
    parser.add_argument("name", help="dataset: " + ", ".join(sorted(DATASETS)))
    parser.add_argument("--out", required=True, metavar="FILE", help="output .npz (its folder must exist)")
    parser.add_argument("--n", type=int, default=None, metavar="N", help="number of points (default: the paper's)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    info = dataset_info(args.name)
    if args.n is not None and args.n < 1:
        raise InvalidOption(f"--n must be >= 1, got {args.n}.")
    if args.seed < 0:
        raise InvalidOption(f"--seed must be a non-negative integer, got {args.seed}.")
    check_writable_destination(args.out)  # fail before the work, not after it
    started = time.perf_counter()
    q, meta = generate_dataset(info.name, n=args.n, seed=args.seed, progress=not args.quiet)
    write_generated_dataset(args.out, q, meta)
    sys.stdout.write(
        f"{info.name}: wrote {q.shape[0]} points (d={meta['ambient_dim']}, l={meta['codim']}, {meta['kind']}) "
        f"to {args.out} in {time.perf_counter() - started:.2f} s\n"
    )
    return 0
