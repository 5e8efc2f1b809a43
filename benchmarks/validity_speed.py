"""Collision checks per second on the 6-DOF cup-carry scene: single-state, batched, and mujoco.batch.

Run: ``python -m benchmarks.validity_speed [--n N] [--repeats R] [--write]``. Prints checks/s of
``MujocoValidityChecker.is_valid`` (one state per call, what OMPL calls), ``are_valid`` (the batched
path), and, for comparison, ``mujoco.batch.Batch.forward(stage=mjSTAGE_POS)`` with 1 and 2 threads;
best of R runs on the same random states, with the ratios between them (the goal: >= 50 k/s
single-threaded). ``--write`` also puts the table into ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import mujoco.batch
import numpy as np

from benchmarks.results_page import add_write_options, write_section
from problems.robots import joint_limits, load_model
from problems.validity import MujocoValidityChecker


def best_rate(run, n: int, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return n / best


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=3)
    add_write_options(parser)
    args = parser.parse_args(argv)
    model = load_model("arm6", "cup_carry")
    lower, upper = joint_limits(model)
    Q = np.random.default_rng(0).uniform(lower, upper, size=(args.n, 6))
    checker = MujocoValidityChecker(model, lower=lower, upper=upper)
    verdicts = checker.are_valid(Q)
    rates = {
        "is_valid (single)": best_rate(lambda: [checker.is_valid(q) for q in Q], args.n, args.repeats),
        "are_valid (batched loop)": best_rate(lambda: checker.are_valid(Q), args.n, args.repeats),
    }
    for threads in (1, 2):
        batch = mujoco.batch.Batch(model, args.n, nthread=threads)
        qpos, ncon = batch.bind("qpos"), batch.bind("ncon")  # bind before the call

        def run(batch=batch, qpos=qpos):
            qpos[:] = Q
            batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)

        rates[f"mujoco.batch, {threads} thread(s)"] = best_rate(run, args.n, args.repeats)
        assert np.array_equal(ncon == 0, verdicts), "mujoco.batch disagrees with the checker"
    reference = rates["is_valid (single)"]
    for name, rate in rates.items():
        print(f"{name:32s} {rate / 1e3:8.1f} k checks/s   x{rate / reference:5.2f}")
    print(f"valid fraction {verdicts.mean():.3f}; N={args.n}; best of {args.repeats}")
    print(json.dumps({"checks_per_second": rates, "n": args.n, "mujoco": mujoco.__version__}))
    if args.write:
        rows = ["| path | checks/s | ratio to single |", "|---|---|---|"]
        rows += [f"| {name} | {rate / 1e3:.1f} k | {rate / reference:.2f} |" for name, rate in rates.items()]
        body = (
            f"## Validity checks (6-DOF cup-carry scene)\n\nN = {args.n} random states in the joint box, best of "
            f"{args.repeats}; {100 * verdicts.mean():.1f} % valid.\n\n" + "\n".join(rows)
        )
        command = f"python -m benchmarks.validity_speed --n {args.n} --repeats {args.repeats} --write"
        write_section("validity_speed", command, body, args.page)


if __name__ == "__main__":
    main()
