"""Generation time of each dataset at the paper's N (and the circle's default).

Run: ``python benchmarks/dataset_speed.py [NAME ...]``. Prints seconds, points/s, the acceptance rate
of the candidates and the largest ground-truth |h| over the points. Orient (N = 21153) must stay
within 30 s.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from problems.dataset_catalog import dataset_names
from problems.datasets import generate_dataset, ground_truth_for


def main(names: list[str]) -> None:
    rows = {}
    for name in names or dataset_names():
        start = time.perf_counter()
        q, meta = generate_dataset(name, seed=0, progress=False)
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


if __name__ == "__main__":
    main(sys.argv[1:])
