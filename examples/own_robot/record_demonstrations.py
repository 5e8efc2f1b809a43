"""Record demonstrations: arm configurations at which the gripper points straight down.

The constraint has l = 2 equations on the d = 7 arm joints: the z-axis of the gripper site,
z(q), must equal (0, 0, -1) (a unit vector has two free components). Each demonstration is made
by drawing q uniformly within the joint limits and projecting it onto the constraint with damped
Gauss-Newton steps, q <- q - J^T (J J^T + damping I)^-1 h(q), on the residual h(q) = z(q) - (0, 0, -1),
whose Jacobian is J = dz/dq = -[z]x jacr (jacr: MuJoCo's rotational Jacobian of the site). All
samples of a batch take their steps together. A projected q is kept when it converged, lies within
the joint limits and the robot touches nothing (contacts among the other bodies, such as the cup on
its shelf, do not count). The joints that are not planned (fingers, cup) stay at the home keyframe.

The result is a plain ``.npy`` file of shape (N, 7), columns in the order of ``scene.ARM_JOINTS``.
Run ``python record_demonstrations.py --help``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt
from scene import ARM_JOINTS, EXAMPLE_DIR, GRIP_SITE, HOME_KEY, count_robot_contacts, robot_geoms, write_scene

from learned_constraints.atomic_files import atomic_write

#: The direction the gripper must point in, world coordinates.
DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class RecordingOptions:
    """Settings of :func:`record_demonstrations`.

    Attributes:
        n_samples: N, the number of demonstrations to keep.
        seed: Seed of the random start configurations.
        tolerance: Largest accepted constraint error ||z(q) - (0, 0, -1)||.
        max_iterations: Gauss-Newton steps before a start counts as not converged.
        damping: Added to the diagonal of J J^T (J has rank 2, the 3x3 matrix needs it).
        batch_size: Start configurations projected together.
    """

    n_samples: int = 5000
    seed: int = 0
    tolerance: float = 1e-8
    max_iterations: int = 50
    damping: float = 1e-6
    batch_size: int = 4096

    def __post_init__(self) -> None:
        if self.n_samples < 1:
            raise ValueError(f"n_samples must be >= 1, got {self.n_samples}.")
        if self.tolerance <= 0:
            raise ValueError(f"tolerance must be > 0, got {self.tolerance}.")
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}.")
        if self.damping <= 0:
            raise ValueError(f"damping must be > 0, got {self.damping}.")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}.")


def _skew(vectors: np.ndarray) -> np.ndarray:
    """Cross-product matrices: v (..., 3) -> [v]x (..., 3, 3), so that [v]x w = v x w."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)


class ArmKinematics:
    """The gripper site's z-axis and its Jacobian over the planned joints, for many configurations.

    Args:
        model: The compiled scene.
        site: Name or index of the gripper site.
        joint_names: The d planned hinge joints, in the order of the columns of q.

    Raises:
        ValueError: A joint is not a hinge.
    """

    def __init__(self, model: mujoco.MjModel, site: str | int, joint_names: Sequence[str] = ARM_JOINTS) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        if model.nkey and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY) >= 0:
            mujoco.mj_resetDataKeyframe(model, self.data, model.key(HOME_KEY).id)
        self.site = model.site(site).id
        joints = [model.joint(name) for name in joint_names]
        not_hinges = [joint.name for joint in joints if joint.type[0] != mujoco.mjtJoint.mjJNT_HINGE]
        if not_hinges:
            raise ValueError(f"Only hinge joints can be planned here; {not_hinges} are not hinges.")
        self.qpos_indices = np.array([joint.qposadr[0] for joint in joints])  # where q goes in qpos
        self.dof_indices = np.array([joint.dofadr[0] for joint in joints])  # its columns of the Jacobian
        self.lower = np.array([joint.range[0] for joint in joints])
        self.upper = np.array([joint.range[1] for joint in joints])
        self._jacr = np.zeros((3, model.nv))

    def axes(self, Q: np.ndarray, jacobians: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """The site's z-axis z(q) and dz/dq at each row of Q.

        Args:
            Q: Configurations, shape (N, d) [rad].
            jacobians: Also compute dz/dq.

        Returns:
            z: Shape (N, 3). dz/dq: shape (N, 3, d), or None.
        """
        model, data, site = self.model, self.data, self.site
        Z = np.empty((len(Q), 3))
        jacr = np.empty((len(Q), 3, len(self.dof_indices))) if jacobians else None
        for row, q in enumerate(Q):
            data.qpos[self.qpos_indices] = q
            mujoco.mj_kinematics(model, data)
            Z[row] = data.site_xmat[site, 2::3]  # third column of the row-major rotation matrix
            if jacobians:
                mujoco.mj_comPos(model, data)  # mj_jacSite needs it; without it the Jacobian is wrong
                mujoco.mj_jacSite(model, data, None, self._jacr, site)
                jacr[row] = self._jacr[:, self.dof_indices]
        if not jacobians:
            return Z, None
        return Z, -_skew(Z) @ jacr  # column i: (rotation axis of joint i) x z


def pointing_down_error(
    model: mujoco.MjModel, site: str | int, Q: npt.ArrayLike, joint_names: Sequence[str] = ARM_JOINTS
) -> np.ndarray:
    """The true constraint error ||z(q) - (0, 0, -1)|| of each configuration.

    Args:
        model: The compiled scene.
        site: Name or index of the gripper site.
        Q: Configurations of the planned joints, shape (N, d) [rad].
        joint_names: The d joints of the columns of Q.

    Returns:
        Shape (N,); 0 means pointing straight down, 2 straight up.
    """
    kinematics = ArmKinematics(model, site, joint_names)
    Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
    if Q.ndim != 2 or Q.shape[1] != len(kinematics.qpos_indices):
        raise ValueError(f"Q must have shape (N, {len(kinematics.qpos_indices)}), got {Q.shape}.")
    Z, _ = kinematics.axes(Q, jacobians=False)
    return np.linalg.norm(Z - DOWN, axis=1)


def project_pointing_down(
    kinematics: ArmKinematics, Q: np.ndarray, options: RecordingOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Damped Gauss-Newton projection of every row of Q onto z(q) = (0, 0, -1).

    Args:
        kinematics: The arm.
        Q: Start configurations, shape (N, d) [rad].
        options: Tolerance, iterations and damping.

    Returns:
        The projected configurations, wrapped to [-pi, pi), shape (N, d), and which rows
        converged, shape (N,) bool.
    """
    Q = Q.copy()
    converged = np.zeros(len(Q), dtype=bool)
    active = np.arange(len(Q))
    regularizer = options.damping * np.eye(3)
    for _ in range(options.max_iterations + 1):
        Z, J = kinematics.axes(Q[active])
        H = Z - DOWN  # residuals, shape (B, 3)
        done = np.linalg.norm(H, axis=1) < options.tolerance
        converged[active[done]] = True
        active, H, J = active[~done], H[~done], J[~done]
        if active.size == 0:
            break
        # q <- q - J^T (J J^T + damping I)^-1 h, for all active rows at once.
        step = np.linalg.solve(J @ J.transpose(0, 2, 1) + regularizer, H[..., None])
        Q[active] -= (J.transpose(0, 2, 1) @ step)[..., 0]
    return (Q + np.pi) % (2 * np.pi) - np.pi, converged


def record_demonstrations(
    model: mujoco.MjModel, site: str | int = GRIP_SITE, options: RecordingOptions | None = None
) -> tuple[np.ndarray, dict[str, float]]:
    """Make N collision-free configurations with the gripper pointing straight down.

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
        Q0 = rng.uniform(kinematics.lower, kinematics.upper, size=(options.batch_size, len(kinematics.lower)))
        Q, converged = project_pointing_down(kinematics, Q0, options)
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
        "--scene",
        type=Path,
        default=EXAMPLE_DIR / "scene.xml",
        help="scene file, written by scene.py if missing (default: %(default)s)",
    )
    parser.add_argument(
        "--out", type=Path, default=EXAMPLE_DIR / "demonstrations.npy", help="output .npy (default: %(default)s)"
    )
    args = parser.parse_args()
    options = RecordingOptions(n_samples=args.n_samples, seed=args.seed)

    if not args.scene.exists():
        print(f"Writing the scene {write_scene(args.scene.parent)}")
    model = mujoco.MjModel.from_xml_path(str(args.scene))
    print(f"Recording {options.n_samples} configurations of {len(ARM_JOINTS)} joints with '{GRIP_SITE}' pointing down:")
    Q, statistics = record_demonstrations(model, GRIP_SITE, options)
    save_npy(args.out, Q)
    error = pointing_down_error(model, GRIP_SITE, Q)
    print(
        f"Wrote {args.out}, shape {Q.shape}, in {statistics['seconds']:.1f} s; "
        f"kept {statistics['kept_share']:.1%} of the random starts; largest constraint error {error.max():.1e}; "
        f"validity check {statistics['check_seconds_per_configuration'] * 1e6:.0f} us per configuration."
    )


if __name__ == "__main__":
    main()
