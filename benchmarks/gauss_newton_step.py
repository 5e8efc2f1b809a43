"""The minimum-norm Gauss-Newton step over a batch of points: numpy, a numba loop, torch; and first use.

Run: ``python -m benchmarks.gauss_newton_step [--sizes N ...] [--repeats R] [--fresh-repeats F] [--write]``.
For N random points with l constraints in d dimensions (l = 1, 2, 5; d = 3, 8; l < d), prints the best
of R wall times of the step ``J^T (J J^T + ridge I)^-1 h`` over the batch by

* ``numpy``: :func:`learned_constraints.newton.batched.gauss_newton_step` (batched);
* ``numba loop``: a jitted loop over :func:`learned_constraints.newton.point.min_norm_step`;
* ``torch``: :func:`learned_constraints.ecomann.losses.gauss_newton_steps` (float64, no gradient,
  one thread);

and the largest difference between the numba and numpy steps. Then, in fresh interpreters (median
of F), the wall time of a first step on 100 points by numpy and by the numba loop, loaded from
numba's cache: what a process that uses no numba otherwise (the analytic planners) would pay.
``--write`` also puts the tables into ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numba
import numpy as np

from benchmarks.results_page import add_write_options, write_section
from learned_constraints.newton import RIDGE, gauss_newton_step
from learned_constraints.newton.point import min_norm_step

SHAPES = [(l, d) for l in (1, 2, 5) for d in (3, 8) if l < d]
"""(l, d) of the grid: the manifold dimension d - l must be at least 1."""

FIRST_STEP = {
    "numpy": "from learned_constraints.newton import gauss_newton_step as step",
    "numba loop": "from benchmarks.gauss_newton_step import numba_steps as step",
}
"""How a fresh interpreter gets each batched step for its first call."""


@numba.njit(cache=True)
def numba_steps(values, jacobians):
    """:func:`min_norm_step` at every point: (N, l), (N, l, d) -> (N, d), NaN where no step exists."""
    n, l, d = jacobians.shape
    steps = np.empty((n, d))
    gram, weights = np.empty((l, l)), np.empty(l)
    for i in range(n):
        if not min_norm_step(values[i], jacobians[i], RIDGE, steps[i], gram, weights):
            steps[i] = np.nan
    return steps


def best_seconds(run, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - started)
    return best


def batch_times(n: int, l: int, d: int, repeats: int, rng: np.random.Generator) -> dict[str, float]:
    """Best seconds of each backend on one random batch, and the numba-numpy difference."""
    import torch

    from learned_constraints.ecomann.losses import gauss_newton_steps

    values, jacobians = rng.standard_normal((n, l)), rng.standard_normal((n, l, d))
    torch_values, torch_jacobians = torch.from_numpy(values), torch.from_numpy(jacobians)
    with torch.no_grad():
        seconds = {
            "numpy": best_seconds(lambda: gauss_newton_step(values, jacobians), repeats),
            "numba loop": best_seconds(lambda: numba_steps(values, jacobians), repeats),
            "torch": best_seconds(lambda: gauss_newton_steps(torch_values, torch_jacobians), repeats),
        }
    difference = np.abs(numba_steps(values, jacobians) - gauss_newton_step(values, jacobians)).max()
    return seconds | {"max |numba - numpy|": float(difference)}


def first_step_seconds(repeats: int) -> dict[str, float]:
    """Median wall time of a fresh interpreter importing each step and calling it once on 100 points."""
    call = "\nimport numpy as np\nstep(np.ones((100, 2)), np.random.default_rng(0).standard_normal((100, 2, 8)))"
    seconds = {}
    for name, code in {"python and numpy": "import numpy", **FIRST_STEP}.items():
        times = []
        for _ in range(repeats):
            started = time.perf_counter()
            subprocess.run([sys.executable, "-c", code + ("" if name == "python and numpy" else call)], check=True)
            times.append(time.perf_counter() - started)
        seconds[name] = statistics.median(times)
    return seconds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--fresh-repeats", type=int, default=5)
    add_write_options(parser)
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    numba_steps(np.zeros((1, 1)), np.ones((1, 1, 2)))  # compile (or load) before timing
    rng = np.random.default_rng(0)
    rows = ["| N | l | d | numpy | numba loop | torch | numpy / numba |", "|---|---|---|---|---|---|---|"]
    results = []
    print(f"{'N':>7} {'l':>2} {'d':>2} {'numpy':>10} {'numba loop':>11} {'torch':>10}  numpy/numba  max|diff|")
    for n in args.sizes:
        for l, d in SHAPES:
            times = batch_times(n, l, d, args.repeats, rng)
            ms = {name: 1e3 * value for name, value in times.items() if name != "max |numba - numpy|"}
            ratio = times["numpy"] / times["numba loop"]
            print(f"{n:7d} {l:2d} {d:2d} {ms['numpy']:8.3f} ms {ms['numba loop']:8.3f} ms {ms['torch']:7.3f} ms"
                  f"  {ratio:10.1f}  {times['max |numba - numpy|']:.1e}", flush=True)  # fmt: skip
            rows.append(f"| {n} | {l} | {d} | {ms['numpy']:.3f} ms | {ms['numba loop']:.3f} ms | "
                        f"{ms['torch']:.3f} ms | {ratio:.1f} |")  # fmt: skip
            results.append({"n": n, "l": l, "d": d, "seconds": times})
    first = first_step_seconds(args.fresh_repeats)
    for name, seconds in first.items():
        print(f"fresh interpreter, {name:30s} {seconds:6.2f} s")
    print(json.dumps({"batches": results, "fresh_interpreter_seconds": first, "numba": numba.__version__,
                      "numpy": np.__version__, "torch": torch.__version__, "seed": 0}))  # fmt: skip
    if args.write:
        first_rows = ["| fresh interpreter | median wall time |", "|---|---|"]
        first_rows += [f"| {name} | {seconds:.2f} s |" for name, seconds in first.items()]
        body = (
            f"## The minimum-norm Gauss-Newton step over a batch\n\nRandom h and J, best of {args.repeats}; torch "
            "in float64 without gradients, one thread.\n\n" + "\n".join(rows) + "\n\nA first step on 100 points "
            f"(l = 2, d = 8) in a fresh interpreter, median of {args.fresh_repeats}, numba's code loaded from its "
            "cache:\n\n" + "\n".join(first_rows)
        )
        command = (
            f"python -m benchmarks.gauss_newton_step --sizes {' '.join(map(str, args.sizes))} "
            f"--repeats {args.repeats} --fresh-repeats {args.fresh_repeats} --write"
        )
        write_section("gauss_newton_step", command, body, args.page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
