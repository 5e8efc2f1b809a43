"""Generation time of each dataset at the paper's N (and the circle's default).

Run: ``python -m benchmarks.dataset_speed [NAME ...] [--n N] [--write]``. Prints seconds, points/s,
the acceptance rate of the candidates and the largest ground-truth |h| over the points (at the
paper's N unless ``--n``). Orient (N = 21153) must stay within 30 s. ``--write`` also puts the
table into ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from benchmarks.results_page import add_write_options, write_section
from problems.dataset_catalog import dataset_names
from problems.datasets import generate_dataset, ground_truth_for


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("names", nargs="*", help="datasets (default: all)")
    parser.add_argument("--n", type=int, default=None, help="points per dataset (default: the paper's)")
    add_write_options(parser)
    args = parser.parse_args(argv)
    rows = {}
    for name in args.names or dataset_names():
        start = time.perf_counter()
        q, meta = generate_dataset(name, n=args.n, seed=0, progress=False)
        elapsed = time.perf_counter() - start
        error = float(np.abs(ground_truth_for(meta).h(q)).max())
        rows[name] = {
            "n": len(q),
            "d": meta["ambient_dim"],
            "l": meta["codim"],
            "seconds": elapsed,
            "acceptance": meta.get("acceptance"),
            "max_abs_h": error,
        }
        acceptance = "-" if meta.get("acceptance") is None else f"{meta['acceptance']:.2f}"
        print(
            f"{name:9s} N={len(q):6d} d={meta['ambient_dim']} l={meta['codim']}  {elapsed:7.2f} s  "
            f"{len(q) / elapsed:9.0f} pts/s  acceptance {acceptance:>4s}  max|h| {error:.1e}"
        )
    print(json.dumps(rows))
    if args.write:
        table = ["| dataset | N | d, l | time | points/s | acceptance | max abs h |", "|---|---|---|---|---|---|---|"]
        for name, row in rows.items():
            acceptance = "-" if row["acceptance"] is None else f"{row['acceptance']:.2f}"
            table.append(
                f"| {name} | {row['n']} | {row['d']}, {row['l']} | {row['seconds']:.2f} s | "
                f"{row['n'] / row['seconds']:.0f} | {acceptance} | {row['max_abs_h']:.1e} |"
            )
        size = "the paper's N" if args.n is None else f"N = {args.n}"
        body = f"## Dataset generation\n\nSeed 0, {size}.\n\n" + "\n".join(table)
        command = " ".join(
            ["python -m benchmarks.dataset_speed", *args.names, *(["--n", str(args.n)] if args.n else [])]
        )
        write_section("dataset_speed", f"{command} --write", body, args.page)


if __name__ == "__main__":
    main(sys.argv[1:])
