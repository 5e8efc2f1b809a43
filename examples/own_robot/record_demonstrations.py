"""Record idealised demonstrations: uniform samples exactly on the true constraint.

Each demonstration is made by drawing q uniformly within the joint limits and projecting it onto
the example's true constraint (``ground_truth.py``: the gripper points straight down with its site
at ``ground_truth.HEIGHT``; l = 3 equations on the d = 7 arm joints) with damped Gauss-Newton
steps. A projected q is kept when it converged, lies within the joint limits and the robot touches
nothing (contacts among the other bodies, such as the cup on its shelf, do not count), after
optional Gaussian encoder noise (``--joint-noise``). The joints that are not planned (fingers,
cup) stay at the home keyframe.

Only someone who knows h can record this way: it is the "uniform" regime a benchmark compares
against. ``record_strokes.py`` records the way a person would, by moving the gripper.

The result is a plain ``.npy`` file of shape (N, 7), columns in the order of ``scene.ARM_JOINTS``.
Run ``python record_demonstrations.py --help``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from ground_truth import ArmKinematics, ProjectionOptions, project_onto_truth, true_errors
from scene import ARM_JOINTS, EXAMPLE_DIR, GRIP_SITE, count_robot_contacts, robot_geoms, write_scene

from learned_constraints.atomic_files import atomic_write


@dataclass(frozen=True)
class RecordingOptions:
    """Settings of :func:`record_demonstrations`.

    Attributes:
        n_samples: N, the number of demonstrations to keep.
        seed: Seed of the random start configurations and of the encoder noise.
        joint_noise: Standard deviation of the Gaussian noise added to every joint [rad]; 0 for none.
        projection: Tolerance, iterations and damping of the projection onto the true constraint.
        batch_size: Start configurations projected together.
    """

    n_samples: int = 5000
    seed: int = 0
    joint_noise: float = 0.0
    projection: ProjectionOptions = ProjectionOptions()
    batch_size: int = 4096

    def __post_init__(self) -> None:
        if self.n_samples < 1:
            raise ValueError(f"n_samples must be >= 1, got {self.n_samples}.")
        if not self.joint_noise >= 0:
            raise ValueError(f"joint_noise must be >= 0 [rad], got {self.joint_noise}.")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}.")


def record_demonstrations(
    model: mujoco.MjModel, site: str | int = GRIP_SITE, options: RecordingOptions | None = None
) -> tuple[np.ndarray, dict[str, float]]:
    """Make N collision-free configurations on the true constraint (plus encoder noise, if asked).

    Args:
        model: The compiled scene (the other joints are held at its ``home`` keyframe).
        site: Name or index of the gripper site.
        options: Settings; default ``RecordingOptions()``.

    Returns:
        The demonstrations, shape (N, d) [rad], and statistics: ``n_drawn`` (random starts used),
        ``kept_share`` (kept / drawn), ``seconds``, ``check_seconds_per_configuration``
        (``mj_kinematics`` + ``mj_collision``).
    """
    options = RecordingOptions() if options is None else options
    kinematics = ArmKinematics(model, site)
    data = kinematics.data
    robot_geom_mask = robot_geoms(model)
    rng = np.random.default_rng(options.seed)
    kept: list[np.ndarray] = []
    n_kept = n_drawn = n_checked = 0
    check_seconds = 0.0
    start = time.perf_counter()
    while n_kept < options.n_samples:
        Q0 = rng.uniform(kinematics.lower, kinematics.upper, size=(options.batch_size, kinematics.d))
        Q, converged = project_onto_truth(kinematics, Q0, options.projection)
        Q += rng.normal(0.0, options.joint_noise, size=Q.shape) if options.joint_noise > 0 else 0.0
        candidates = np.flatnonzero(converged & np.all((Q >= kinematics.lower) & (Q <= kinematics.upper), axis=1))
        valid = np.zeros(len(Q), dtype=bool)
        tic = time.perf_counter()
        for row in candidates:
            data.qpos[kinematics.qpos_indices] = Q[row]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
            valid[row] = count_robot_contacts(data, robot_geom_mask) == 0
        check_seconds += time.perf_counter() - tic
        n_checked += len(candidates)
        # Use the batch only up to the start that completes N, so that kept_share is exact.
        still_needed = options.n_samples - n_kept
        used = len(Q) if valid.sum() <= still_needed else np.flatnonzero(valid)[still_needed - 1] + 1
        kept.append(Q[:used][valid[:used]])
        n_kept += int(valid[:used].sum())
        n_drawn += int(used)
        print(
            f"  {n_kept:>6d} / {options.n_samples} kept from {n_drawn} random starts "
            f"({n_kept / n_drawn:.1%}), {time.perf_counter() - start:.1f} s",
            flush=True,
        )
    statistics = {
        "n_drawn": float(n_drawn),
        "kept_share": n_kept / n_drawn,
        "seconds": time.perf_counter() - start,
        "check_seconds_per_configuration": check_seconds / max(n_checked, 1),
    }
    return np.concatenate(kept), statistics


def save_npy(path: str | Path, array: np.ndarray) -> None:
    """Write ``array`` to ``path`` as ``.npy``, atomically (a temporary file, then ``os.replace``)."""
    with atomic_write(path, "wb") as handle:
        np.save(handle, array)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-n", "--n-samples", type=int, default=5000, help="N, demonstrations to keep (default 5000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    parser.add_argument(
        "--joint-noise",
        type=float,
        default=0.0,
        metavar="RAD",
        help="encoder noise, standard deviation [rad] (default 0)",
    )
    parser.add_argument(
        "--scene",
        type=Path,
        default=EXAMPLE_DIR / "scene.xml",
        help="scene file, written by scene.py if missing (default: %(default)s)",
    )
    parser.add_argument(
        "--out", type=Path, default=EXAMPLE_DIR / "demonstrations.npy", help="output .npy (default: %(default)s)"
    )
    args = parser.parse_args()
    try:
        options = RecordingOptions(n_samples=args.n_samples, seed=args.seed, joint_noise=args.joint_noise)
    except ValueError as error:
        parser.error(str(error))

    if not args.scene.exists():
        print(f"Writing the scene {write_scene(args.scene.parent)}")
    model = mujoco.MjModel.from_xml_path(str(args.scene))
    print(f"Recording {options.n_samples} configurations of {len(ARM_JOINTS)} joints on the true constraint:")
    Q, statistics = record_demonstrations(model, GRIP_SITE, options)
    save_npy(args.out, Q)
    position_error, angle_error = true_errors(model, Q)
    print(
        f"Wrote {args.out}, shape {Q.shape}, in {statistics['seconds']:.1f} s; "
        f"kept {statistics['kept_share']:.1%} of the random starts; largest true errors "
        f"{position_error.max():.1e} m in height, {angle_error.max():.1e} rad in tilt; "
        f"validity check {statistics['check_seconds_per_configuration'] * 1e6:.0f} us per configuration."
    )


if __name__ == "__main__":
    main()
