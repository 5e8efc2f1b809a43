"""What ECoMaNN gains from seeing a robot's site poses instead of its joint angles, at equal budget.

For each robot dataset (``plane``: arm3, ``orient``: arm6, and the Panda demonstrations of
examples/own_robot), trains ECoMaNN twice with the same seed, points and epochs: on the joint
angles, and with ``features`` (the sites' poses; normals from the features, a tenth of the level
spacing). Scores both with the authors' protocol (box probes projected with the model, success
when the true error is below 0.1) against the true constraint.

    python -m benchmarks.feature_inputs [--n 2000] [--epochs 5] [--mining-rounds R]
        [--refinement-iterations N] [--probes 1000] [--write]

``--mining-rounds``, ``--refinement-iterations`` (both ECoMaNN's defaults unless given) and
``--probes`` make a small, quick run (the test of ``--write``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

import learned_constraints as lc
from benchmarks.results_page import REPO, add_write_options, write_section
from learned_constraints.evaluation import evaluate_projection
from learned_constraints.kinematic_features import KinematicFeatures
from problems.datasets import generate_dataset, ground_truth_for, site_features

sys.path.insert(0, str(REPO / "examples" / "own_robot"))
import ground_truth  # noqa: E402  (the example's own scripts, not a package)
import record_demonstrations  # noqa: E402
import scene  # noqa: E402


class _PointingDown:
    """The Panda example's true constraint as a ground truth for evaluation: per configuration, the
    height error [m] and the tilt [rad] of the gripper (``ground_truth.true_errors``), shape (N, 2)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model

    def h(self, Q: np.ndarray) -> np.ndarray:
        return np.column_stack(ground_truth.true_errors(self.model, Q))


def _cases(n: int, folder: Path):
    """(name, X, codim, ground truth, features) per dataset."""
    for name in ("plane", "orient"):
        X, meta = generate_dataset(name, n, seed=0, progress=False)
        yield name, X, int(meta["codim"]), ground_truth_for(meta), site_features(name)
    model = mujoco.MjModel.from_xml_path(str(scene.write_scene(folder)))
    options = record_demonstrations.RecordingOptions(n_samples=n, seed=0)
    X, _ = record_demonstrations.record_demonstrations(model, scene.GRIP_SITE, options)
    features = KinematicFeatures.from_model(model, scene.ARM_JOINTS, [scene.GRIP_SITE], keyframe=scene.HOME_KEY)
    yield "Panda pointing down (examples/own_robot)", X, 3, _PointingDown(model), features


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=2000, help="training points per dataset (default 2000)")
    parser.add_argument("--epochs", type=int, default=5, help="epochs, the same for both inputs (default 5)")
    parser.add_argument("--mining-rounds", type=int, default=None, help="mining rounds (default: ECoMaNN's)")
    parser.add_argument(
        "--refinement-iterations", type=int, default=None, help="zero-set refinement iterations (default: ECoMaNN's)"
    )
    parser.add_argument("--probes", type=int, default=1000, help="box probes per model (default 1000)")
    add_write_options(parser)
    args = parser.parse_args(argv)
    rows = ["| dataset | input | success | median true error | training time |", "|---|---|---|---|---|"]
    training = {"mining_rounds": args.mining_rounds, "refinement_iterations": args.refinement_iterations}
    training = {name: value for name, value in training.items() if value is not None}
    with tempfile.TemporaryDirectory() as folder:
        for name, X, codim, truth, features in _cases(args.n, Path(folder)):
            for label, chosen in (("joint angles", None), (f"site poses ({', '.join(features.site_names)})", features)):
                started = time.perf_counter()
                model = lc.ECoMaNN(codim=codim, epochs=args.epochs, progress=False, seed=0, features=chosen, **training)
                model.fit(X)
                seconds = time.perf_counter() - started
                report = evaluate_projection(model, X, truth, n_probes=args.probes, seed=1)
                median = "-" if report.median_true_error is None else f"{report.median_true_error:.4f}"
                row = f"| {name} | {label} | {100 * report.success_fraction:.1f} % | {median} | {seconds:.0f} s |"
                print(row, flush=True)
                rows.append(row)
    if args.write:
        parts = [f"{args.epochs} epochs"]
        parts.append("mining as default" if args.mining_rounds is None else f"{args.mining_rounds} mining rounds")
        parts += [] if args.refinement_iterations is None else [f"{args.refinement_iterations} refinement iterations"]
        budget = ", ".join(parts[:-1]) + " and " + parts[-1]
        body = (
            "## ECoMaNN on site poses against joint angles\n\n"
            f"{args.n} points per dataset, {budget}, seed 0, {args.probes} box probes.\n\n" + "\n".join(rows)
        )
        options = [f"--{name.replace('_', '-')} {value}" for name, value in training.items()]
        options += [] if args.probes == 1000 else [f"--probes {args.probes}"]
        command = " ".join(
            ["python -m benchmarks.feature_inputs", f"--n {args.n} --epochs {args.epochs}", *options, "--write"]
        )
        write_section("feature_inputs", command, body, args.page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
