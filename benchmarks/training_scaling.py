"""How ECoMaNN's training cost grows with the data: wall time and projection success with its defaults.

Usage::

    python -m benchmarks.training_scaling [--cases sphere-2000 ...] [--scale S] [--epochs E]
        [--mining-rounds R] [--refinement-iterations I] [--probes 1000] [--write]

Cases: the unit sphere in R^3 at N = 2 000, 10 000 and 50 000 points (the cost in N), unit
hyperspheres in R^6 and R^8 at N = 10 000 (the cost in d), and manifolds no default was chosen
on: the 3-sphere in R^4 (unit quaternions, 3 000 points), a torus in R^3 (R = 1, r = 0.4, 3 000
points) and the Clifford torus in R^4 (l = 2, 3 000 points). Each is sampled uniformly (seed 0),
fitted by ``lc.ECoMaNN(seed=0)`` on one torch thread, and scored with the authors' protocol (probes
uniform in the data's box, success = converged and ||h_true|| < 0.1). ``--scale`` multiplies every
N, and ``--epochs``, ``--mining-rounds`` and ``--refinement-iterations`` replace the defaults, for a
small, quick run (the test of ``--write``); ``--write`` puts the table into docs/results.md.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

import learned_constraints as lc
from benchmarks.ecomann_budget import add_budget_arguments, budget_flags, budget_phrase, chosen_budget
from benchmarks.exact_constraints import Torus
from benchmarks.results_page import add_write_options, write_section
from learned_constraints.evaluation import evaluate_projection
from problems.analytic import Sphere


class CliffordTorus:
    """The flat torus x1^2 + x2^2 = x3^2 + x4^2 = 1/2 in R^4 (l = 2), with a sampler."""

    def h(self, X: np.ndarray) -> np.ndarray:
        return np.stack([np.hypot(X[:, 0], X[:, 1]), np.hypot(X[:, 2], X[:, 3])], axis=1) - np.sqrt(0.5)

    @staticmethod
    def sample(n: int, seed: int) -> np.ndarray:
        u, v = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, (2, n))
        return np.sqrt(0.5) * np.stack([np.cos(u), np.sin(u), np.cos(v), np.sin(v)], axis=1)


def _sphere_points(n: int, d: int, seed: int) -> np.ndarray:
    x = np.random.default_rng(seed).normal(size=(n, d))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


@dataclass(frozen=True)
class Case:
    """One manifold: N (before ``--scale``), how to sample n points with a seed, its true constraint."""

    n: int
    sample: Callable[[int, int], np.ndarray]
    truth: object


CASES = {
    "sphere-2000": Case(2_000, lambda n, seed: _sphere_points(n, 3, seed), Sphere(np.zeros(3), 1.0)),
    "sphere-10000": Case(10_000, lambda n, seed: _sphere_points(n, 3, seed), Sphere(np.zeros(3), 1.0)),
    "sphere-50000": Case(50_000, lambda n, seed: _sphere_points(n, 3, seed), Sphere(np.zeros(3), 1.0)),
    "3-sphere": Case(3_000, lambda n, seed: _sphere_points(n, 4, seed), Sphere(np.zeros(4), 1.0)),
    "hypersphere-6d": Case(10_000, lambda n, seed: _sphere_points(n, 6, seed), Sphere(np.zeros(6), 1.0)),
    "hypersphere-8d": Case(10_000, lambda n, seed: _sphere_points(n, 8, seed), Sphere(np.zeros(8), 1.0)),
    "torus": Case(3_000, Torus.sample, Torus()),
    "clifford-torus": Case(3_000, CliffordTorus.sample, CliffordTorus()),
}


def run_case(name: str, scale: float, budget: dict, n_probes: int) -> dict:
    """Sample, fit and score one case (``budget``: ECoMaNN options replacing its defaults); returns its figures."""
    case = CASES[name]
    X = case.sample(max(50, int(round(case.n * scale))), 0)
    started = time.perf_counter()
    model = lc.ECoMaNN(seed=0, progress=False, **budget).fit(X)
    seconds = time.perf_counter() - started
    report = evaluate_projection(model, X, case.truth, n_probes=n_probes, seed=0)
    return {
        "case": name,
        "n": len(X),
        "d": X.shape[1],
        "l": model.codim,
        "seconds": seconds,
        "epochs": len(model.history_),
        "success": report.success_fraction,
        "median_error": report.median_true_error,
    }


def _table(rows: list[dict]) -> str:
    lines = [
        "| case | N | d | l (estimated) | training time | per 1000 points | epochs | success | median true error |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        median = "-" if row["median_error"] is None else f"{row['median_error']:.1e}"
        lines.append(
            f"| {row['case']} | {row['n']} | {row['d']} | {row['l']} | {row['seconds']:.0f} s "
            f"| {1000 * row['seconds'] / row['n']:.1f} s | {row['epochs']} | {100 * row['success']:.1f} % | {median} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every N (default 1)")
    add_budget_arguments(parser)
    parser.add_argument("--probes", type=int, default=1000, help="box probes per model (default 1000)")
    add_write_options(parser)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    budget = chosen_budget(args)
    rows = []
    for name in args.cases:
        rows.append(run_case(name, args.scale, budget, args.probes))
        print(_table(rows).splitlines()[-1], flush=True)
    if args.write:
        body = (
            "## How ECoMaNN's training grows with the data\n\n"
            f"`lc.ECoMaNN(seed=0)` with its defaults{budget_phrase(budget)}, one torch thread, "
            "on uniform samples (seed 0); "
            f"{args.probes} probes uniform in the data's box; success: converged and ||h_true|| < 0.1. "
            "The torus and the Clifford torus were not used to choose any default.\n\n" + _table(rows)
        )
        write_section("training_scaling", _command(args, budget), body, args.page)
    return 0


def _command(args: argparse.Namespace, budget: dict) -> str:
    """The command line of this run, as a user would type it (without the tests' ``--page``)."""
    parts = ["python -m benchmarks.training_scaling"]
    if list(args.cases) != list(CASES):
        parts.append("--cases " + " ".join(args.cases))
    if args.scale != 1.0:
        parts.append(f"--scale {args.scale:g}")
    parts += budget_flags(budget)
    if args.probes != 1000:
        parts.append(f"--probes {args.probes}")
    return " ".join(parts + ["--write"])


if __name__ == "__main__":
    raise SystemExit(main())
