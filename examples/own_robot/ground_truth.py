"""The example's true constraint: the gripper points straight down at a fixed height.

The constraint has l = 3 equations on the d = 7 arm joints: the z-axis of the gripper site,
z(q), equals (0, 0, -1) (a unit vector has two free components), and the site's height p_z(q)
equals :data:`HEIGHT` (a tool kept on a surface, a cup carried level). The 4-component residual

    h(q) = (z(q) - (0, 0, -1), p_z(q) - HEIGHT)

has the Jacobian J = (-[z]x jacr, jacp_z) of rank 3 (jacr, jacp: MuJoCo's rotational and
translational Jacobians of the site). Nothing in the learning pipeline sees this module: the
demonstration recorders and the benchmarks use it to make idealised demonstrations
(:func:`project_onto_truth`) and to score demonstrations and plans (:func:`true_errors`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt
from scene import ARM_JOINTS, GRIP_SITE, HOME_KEY

from learned_constraints.newton import project_points

#: The direction the gripper must point in, world coordinates.
DOWN = np.array([0.0, 0.0, -1.0])
#: The height of the gripper site [m]: 20 cm above the table top, 8 cm above the can standing
#: on it, and low enough that the arm sweeps over the table and turns from shelf to shelf.
HEIGHT = 0.50


def _skew(vectors: np.ndarray) -> np.ndarray:
    """Cross-product matrices: v (..., 3) -> [v]x (..., 3, 3), so that [v]x w = v x w."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)


class ArmKinematics:
    """The gripper site's pose and Jacobians over the planned joints, for many configurations.

    Args:
        model: The compiled scene (the joints that are not planned stay at its ``home`` keyframe).
        site: Name or index of the gripper site.
        joint_names: The d planned hinge joints, in the order of the columns of q.

    Raises:
        ValueError: A joint is not a hinge.
    """

    def __init__(self, model: mujoco.MjModel, site: str | int = GRIP_SITE, joint_names: Sequence[str] = ARM_JOINTS):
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
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    @property
    def d(self) -> int:
        """The number of planned joints."""
        return len(self.qpos_indices)

    def check(self, Q: npt.ArrayLike) -> np.ndarray:
        """Q as float64 of shape (N, d); raises ValueError for another shape."""
        Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
        if Q.ndim != 2 or Q.shape[1] != self.d:
            raise ValueError(f"Q must have shape (N, {self.d}), one configuration per row; got {Q.shape}.")
        return Q

    def residuals(self, Q: np.ndarray, jacobians: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """The true constraint's residual h(q) and its Jacobian at each row of Q.

        Args:
            Q: Configurations, shape (N, d) [rad].
            jacobians: Also compute dh/dq.

        Returns:
            h: (z - (0, 0, -1), p_z - HEIGHT), shape (N, 4). dh/dq: shape (N, 4, d), or None.
        """
        model, data, site = self.model, self.data, self.site
        H = np.empty((len(Q), 4))
        jacr = np.empty((len(Q), 3, self.d)) if jacobians else None
        jacp_z = np.empty((len(Q), 1, self.d)) if jacobians else None
        for row, q in enumerate(Q):
            data.qpos[self.qpos_indices] = q
            mujoco.mj_kinematics(model, data)
            H[row, :3] = data.site_xmat[site, 2::3]  # third column of the row-major rotation matrix
            H[row, 3] = data.site_xpos[site, 2]
            if jacobians:
                mujoco.mj_comPos(model, data)  # mj_jacSite needs it; without it the Jacobian is wrong
                mujoco.mj_jacSite(model, data, self._jacp, self._jacr, site)
                jacr[row] = self._jacr[:, self.dof_indices]
                jacp_z[row, 0] = self._jacp[2, self.dof_indices]
        Z = H[:, :3].copy()
        H[:, :3] -= DOWN
        H[:, 3] -= HEIGHT
        if not jacobians:
            return H, None
        return H, np.concatenate([-_skew(Z) @ jacr, jacp_z], axis=1)  # dz/dq column i: (axis of joint i) x z


def true_errors(
    model: mujoco.MjModel, Q: npt.ArrayLike, site: str | int = GRIP_SITE, joint_names: Sequence[str] = ARM_JOINTS
) -> tuple[np.ndarray, np.ndarray]:
    """How far each configuration is from the true constraint.

    Args:
        model: The compiled scene.
        Q: Configurations of the planned joints, shape (N, d) [rad].
        site: Name or index of the gripper site.
        joint_names: The d joints of the columns of Q.

    Returns:
        position_error: |p_z - HEIGHT|, shape (N,) [m]. angle_error: the angle between the site's
        z-axis and (0, 0, -1), shape (N,) [rad]; 0 is straight down, pi straight up.

    Raises:
        ValueError: Q does not have d columns.
    """
    kinematics = ArmKinematics(model, site, joint_names)
    H, _ = kinematics.residuals(kinematics.check(Q), jacobians=False)
    chord = np.linalg.norm(H[:, :3], axis=1)  # |z - down| = 2 sin(angle / 2), exact near 0
    return np.abs(H[:, 3]), 2 * np.arcsin(np.clip(chord / 2, 0.0, 1.0))


@dataclass(frozen=True)
class ProjectionOptions:
    """Settings of :func:`project_onto_truth`.

    Attributes:
        tolerance: Largest accepted ||h(q)|| (mixed units: the axis's chord and metres).
        max_iterations: Gauss-Newton steps before a configuration counts as not converged.
    """

    tolerance: float = 1e-8
    max_iterations: int = 50

    def __post_init__(self) -> None:
        if self.tolerance <= 0:
            raise ValueError(f"tolerance must be > 0, got {self.tolerance}.")
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}.")


def project_onto_truth(
    kinematics: ArmKinematics, Q: npt.ArrayLike, options: ProjectionOptions | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Project every row of Q onto the true constraint by learned_constraints' Newton projection.

    Minimum-norm Gauss-Newton steps q <- q - J^T (J J^T + ridge I)^-1 h(q), halved while they do
    not reduce ||h|| (:func:`learned_constraints.newton.project_points`; the ridge keeps the 4 x 4
    J J^T of this rank-3 J invertible), for all rows at once, until ||h|| <= tolerance.

    Args:
        kinematics: The arm.
        Q: Start configurations, shape (N, d) [rad].
        options: Tolerance and iterations; default ``ProjectionOptions()``.

    Returns:
        The projected configurations, wrapped to [-pi, pi), shape (N, d), and which rows
        converged, shape (N,) bool.
    """
    options = ProjectionOptions() if options is None else options
    Q, converged = project_points(
        kinematics.residuals, kinematics.check(Q), tol=options.tolerance, max_iter=options.max_iterations
    )
    return (Q + np.pi) % (2 * np.pi) - np.pi, converged
