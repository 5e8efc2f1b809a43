"""Start-up time of the command line and the planning packages, each in a fresh interpreter.

Run: ``python -m benchmarks.startup [--repeats 5] [--kernels] [--write]``. For each case prints the
median wall time of a fresh ``python -c`` that does it (interpreter start included), whether torch
was imported, and whether numba's compiler started (it imports its implementation library, about a
second, whenever it compiles or loads cached code; the kernel cache's extension modules need neither);
``--write`` also puts the table into ``docs/results.md``. The analytic cases should stay
far below torch's own import time, and so should the planning load path of a learned model
(``lc.load_for_planning`` and its ``LearnedConstraint``, with this machine's kernel cache, and with
an empty one, as on a machine's first learned model), which the estimator's ``lc.load`` is timed
against. The model is a small ECoMaNN trained here first. ``--kernels`` adds a table of the
time to build a network's compiled kernels by its size: with an empty kernel cache (numba compiles
the kernels every tanh MLP shares ahead of time), then in the next process for the same network and
for a new one of the same widths (the process imports the compiled kernels; the new weights are only
arguments).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.results_page import add_write_options, write_section
from learned_constraints.constraint.compiled_mlp import KERNEL_CACHE_VARIABLE

CASES = {
    "python itself": "pass",
    "learned-constraints --help": (
        "from learned_constraints_cli.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass"
    ),
    "import planners": "import planners",
    "plan hourglass --constraint analytic, up to the first solve": (
        "from learned_constraints_cli.cli import build_parser\n"
        "args = build_parser('plan').parse_args(['plan', 'hourglass', '--constraint', 'analytic'])\n"
        "from problems.registry import get_problem\nget_problem(args.problem)"
    ),
    "import learned_constraints; lc.ECoMaNN (torch)": "import learned_constraints as lc\nlc.ECoMaNN",
}


MODEL_CASES = {
    "lc.load_for_planning(model) + LearnedConstraint, warm kernel cache": (
        "import learned_constraints as lc\nlc.LearnedConstraint(lc.load_for_planning(MODEL))",
        False,
    ),
    "lc.load_for_planning(model) + LearnedConstraint, empty kernel cache (a machine's first model)": (
        "import learned_constraints as lc\nlc.LearnedConstraint(lc.load_for_planning(MODEL))",
        True,
    ),
    "lc.load(model) + LearnedConstraint (the estimator), warm kernel cache": (
        "import learned_constraints as lc\nlc.LearnedConstraint(lc.load(MODEL))",
        False,
    ),
}
"""Cases with a saved model (``MODEL``): the code, and whether each run starts with an empty kernel cache."""

TRAIN_MODEL = """
import sys
import numpy as np
import learned_constraints as lc
points = np.random.default_rng(0).standard_normal((300, 3))
points /= np.linalg.norm(points, axis=1, keepdims=True)
lc.ECoMaNN(epochs=1, mining_rounds=0, refinement_iterations=0, progress=False, seed=0).fit(points).save(sys.argv[1])
"""
"""A small ECoMaNN of the unit sphere (the authors' widths, 3-36-24-18-10-1), saved to ``argv[1]``."""

NUMBA_STARTED = "numba.np.arraymath"
"""A module of numba's implementation library, imported when numba compiles or loads cached code."""

MODEL_NOTE = "a small ECoMaNN of the unit sphere (3-36-24-18-10-1)"

KERNEL_SIZES = ((), (32, 32), (64, 64, 64))
"""Hidden widths of the networks of ``--kernels`` (d = 7, l = 2: a 7-joint arm's two constraints)."""

BUILD_KERNELS = """
import sys
import time
import numpy as np
from learned_constraints.constraint import compiled_mlp
sizes = [int(size) for size in sys.argv[1].split(",") if size]
widths = [7, *sizes, 2]
rng = np.random.default_rng(int(sys.argv[2]))
layers = [(rng.standard_normal((n_out, n_in)) / np.sqrt(n_in), rng.standard_normal(n_out))
          for n_in, n_out in zip(widths[:-1], widths[1:])]
started = time.perf_counter()
compiled_mlp.mlp_kernels(layers)
print(time.perf_counter() - started)
"""
"""Prints the seconds ``mlp_kernels`` takes for a random network (seed ``argv[2]``) of the hidden widths ``argv[1]``."""


def time_case(
    code: str, repeats: int, environment: dict | None = None, fresh_cache: bool = False
) -> tuple[float, bool, bool]:
    """Median seconds of a fresh interpreter running ``code``, whether it imported torch, and whether
    it started numba's compiler.

    With ``fresh_cache`` every run gets an empty kernel cache folder of its own."""
    flags = f"{{'torch' in sys.modules}} {{'{NUMBA_STARTED}' in sys.modules}}"
    probe = f'{code}\nimport sys\nsys.stderr.write(f"{flags}")'
    seconds = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as empty:
            env = dict(os.environ if environment is None else environment)
            if fresh_cache:
                env[KERNEL_CACHE_VARIABLE] = empty
            started = time.perf_counter()
            done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, env=env)
            seconds.append(time.perf_counter() - started)
    imported_torch, started_numba = done.stderr.split()[-2:]
    return statistics.median(seconds), imported_torch == "True", started_numba == "True"


def kernel_build_seconds(sizes: tuple[int, ...], environment: dict, seed: int = 0) -> float:
    """Seconds to build the kernels of a random network (``seed``) of hidden widths ``sizes`` in a
    fresh interpreter."""
    argument = ",".join(str(size) for size in sizes)
    done = subprocess.run(
        [sys.executable, "-c", BUILD_KERNELS, argument, str(seed)],
        capture_output=True,
        text=True,
        check=True,
        env=environment,
    )
    return float(done.stdout.split()[-1])


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    add_write_options(parser)
    parser.add_argument("--kernels", action="store_true", help="also time building compiled kernels by network size")
    args = parser.parse_args(argv)
    rows = ["| case | median wall time | torch imported | numba's compiler started |", "|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as folder:
        environment = dict(os.environ)  # the kernel cache of this machine, as a user's plan sees it
        model = Path(folder) / "sphere.npz"
        subprocess.run([sys.executable, "-c", TRAIN_MODEL, str(model)], check=True, env=environment)
        cases = {name: (code, False) for name, code in CASES.items()}
        cases |= {name: (code.replace("MODEL", repr(str(model))), cold) for name, (code, cold) in MODEL_CASES.items()}
        time_case(cases[next(iter(MODEL_CASES))][0], 1, environment)  # the kernels, into the cache if not there yet
        for name, (code, cold) in cases.items():
            seconds, imported_torch, started_numba = time_case(code, args.repeats, environment, fresh_cache=cold)
            print(f"{name:80s} {seconds:6.2f} s   torch imported: {imported_torch}   numba started: "
                  f"{started_numba}", flush=True)  # fmt: skip
            rows.append(f"| {name} | {seconds:.2f} s | {_yes(imported_torch)} | {_yes(started_numba)} |")
        kernel_rows = []
        if args.kernels:
            kernel_rows = [
                "| hidden widths (d = 7, l = 2) | empty cache: compiled ahead of time | next process, the same network "
                "| next process, a new network |",
                "|---|---|---|---|",
            ]
            for sizes in KERNEL_SIZES:
                with tempfile.TemporaryDirectory() as cache:
                    env = {**os.environ, KERNEL_CACHE_VARIABLE: cache}
                    cold, warm = kernel_build_seconds(sizes, env), kernel_build_seconds(sizes, env)
                    new = kernel_build_seconds(sizes, env, seed=1)
                label = f"({', '.join(str(size) for size in sizes)})"
                print(f"kernels of hidden widths {label:14s} cold {cold:6.2f} s   warm {warm:6.2f} s   new network "
                      f"{new:6.2f} s", flush=True)  # fmt: skip
                kernel_rows.append(f"| {label} | {cold:.2f} s | {warm * 1e3:.1f} ms | {new * 1e3:.1f} ms |")
    if args.write:
        body = f"## Start-up\n\nFresh interpreters, median of {args.repeats}; the model: {MODEL_NOTE}.\n\n"
        body += "\n".join(rows)
        if kernel_rows:
            body += (
                "\n\nBuilding a network's compiled kernels (`compiled_mlp.mlp_kernels`), in a fresh interpreter:\n\n"
            )
            body += "\n".join(kernel_rows)
        command = f"python -m benchmarks.startup --repeats {args.repeats}{' --kernels' if args.kernels else ''} --write"
        write_section("startup", command, body, args.page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
