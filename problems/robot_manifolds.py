"""Constraints on a robot's end effector, computed by MuJoCo forward kinematics.

Each equality constraint is an :class:`~problems.analytic.AnalyticManifold` (an
``ompl.base.Constraint`` with ``function``/``jacobian`` for one state, and batched ``h(X)`` /
``jacobians(X)``). The Jacobians come from ``mj_jacSite``; ``tests/problems`` checks them against
finite differences.

The constraints (p: position of the site ``ee`` [m], z: its z-axis, a unit vector):

- :class:`EndEffectorOnPlane` (Plane): ``h = n . p - c`` (l = 1).
- :class:`EndEffectorUpright` (Orient): the z-axis points straight up. ``h = 2 (z_x, z_y) / (1 + z_z)``,
  the stereographic projection of z from the downward pole: l = 2 and full rank wherever z is not
  straight down, zero only at z = +e_z (the upside-down branch z = -e_z, which ``h = (z_x, z_y)``
  would admit, is excluded), and ``||h|| = 2 tan(theta / 2)`` where theta is the tilt from vertical.
- :class:`EndEffectorAtPoint`: ``h = p - p*`` (l = 3), a grasp or place position, any orientation.
- :class:`Handover`: the arm's ``ee`` holds the object upright exactly where the mobile robot's
  ``tray`` site puts it: ``h = [p_ee - p_tray, upright(z_ee)]`` (l = 5, d = 8, manifold dimension 3).
- :class:`TiltCone` (Tilt, an inequality): ``||upright(z)|| <= tolerance``; its ``h`` is the violation.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import InvalidOption
from learned_constraints.min_norm_step import gauss_newton_update
from learned_constraints.projection import RIDGE, project_points

from . import _kernels
from .analytic.base import AnalyticManifold
from .inequalities import Inequality
from .robots import Kinematics, SiteKinematics, axis_jacobian

POLE = 1e-9  # 1 + z_z below this counts as the downward pole, where h is set to (2 / POLE, 0)


def upright_residual(z: np.ndarray) -> np.ndarray:
    """Stereographic coordinates of unit vectors: z (..., 3) -> 2 (z_x, z_y) / (1 + z_z), shape (..., 2).

    At the downward pole itself (1 + z_z < ``POLE``), where the formula is 0 / 0, the value is
    (2 / POLE, 0): far from zero, so z = -e_z is never mistaken for upright.
    """
    denominator = 1.0 + z[..., 2]
    values = 2.0 * z[..., :2] / np.maximum(denominator, POLE)[..., None]
    pole = denominator < POLE
    values[pole] = (2.0 / POLE, 0.0)
    return values


def upright_jacobian(z: np.ndarray, z_jacobian: np.ndarray) -> np.ndarray:
    """d(upright_residual)/dq from z (..., 3) and dz/dq (..., 3, d) -> (..., 2, d)."""
    denominator = np.maximum(1.0 + z[..., 2], POLE)[..., None, None]
    return (
        2.0 * z_jacobian[..., :2, :] / denominator - 2.0 * z[..., :2, None] * z_jacobian[..., 2:3, :] / denominator**2
    )


class RobotManifold(AnalyticManifold):
    """Base class: h from the poses of the sites of a :class:`Kinematics`.

    Subclasses implement ``_values(kin)`` -> (N, l) and ``_jacobians(kin)`` -> (N, l, d) from a
    :class:`SiteKinematics`; this class evaluates the kinematics for one state (OMPL) or a batch.

    Args:
        kinematics: The robot's kinematics, with the sites the subclass reads.
        codim: l.
        name: Report name.
    """

    def __init__(self, kinematics: Kinematics, codim: int, name: str) -> None:
        super().__init__(kinematics.ambient_dim, codim, name)
        self.kinematics = kinematics
        self._values_one = np.empty(codim)
        self._jacobian_one = np.empty((codim, kinematics.ambient_dim))

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        raise NotImplementedError

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        raise NotImplementedError

    # One state, for OMPL: subclasses override function/jacobian with scalar code on MjData.
    def _posed(self, x: np.ndarray, jacobians: bool = False) -> mujoco.MjData:
        """The kinematics' MjData at x (site poses; with ``jacobians`` also cdof for mj_jacSite)."""
        kinematics = self.kinematics
        data = kinematics._data
        data.qpos[: self.ambient_dim] = x
        mujoco.mj_kinematics(kinematics.model, data)
        if jacobians:
            mujoco.mj_comPos(kinematics.model, data)
        return data

    def _site_jacobian(self, data: mujoco.MjData, site: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(jacp (3, d), jacr (3, d)) of site number ``site`` of a posed MjData (views, reused)."""
        kinematics = self.kinematics
        mujoco.mj_jacSite(kinematics.model, data, kinematics._jacp, kinematics._jacr, int(kinematics.site_ids[site]))
        d = self.ambient_dim
        return kinematics._jacp[:, :d], kinematics._jacr[:, :d]

    def _evaluate_one(self, data: mujoco.MjData, values: np.ndarray | None, jacobian: np.ndarray | None) -> None:
        """Fill h (l,) and/or J (l, d) from a posed MjData (``_posed(x, jacobians=J is not None)``)."""
        raise NotImplementedError

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        self._evaluate_one(self._posed(x), out, None)

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        self._evaluate_one(self._posed(x, jacobians=True), None, out)

    def project(self, x: np.ndarray) -> bool:
        """OMPL's projection, whole in one callback: Newton steps ``x -= J^+ h`` until ||h|| <= tolerance.

        Same iteration as OMPL's own (minimum-norm steps, its tolerance and iteration limit), but
        one C++ -> Python call per projection instead of two per Newton step. Gives up (``False``)
        at once where no step exists (J = 0, see :func:`~learned_constraints.min_norm_step.min_norm_step`).
        """
        tolerance, max_iterations = self.getTolerance(), self.getMaxIterations()
        squared_tolerance = tolerance * tolerance
        values, jacobian = self._values_one, self._jacobian_one
        model, data = self.kinematics.model, self.kinematics._data
        qpos = data.qpos[: self.ambient_dim]
        evaluate, kinematics, com_pos = self._evaluate_one, mujoco.mj_kinematics, mujoco.mj_comPos
        squared_norm, update = _kernels.squared_norm, gauss_newton_update
        for iteration in range(max_iterations + 1):
            qpos[:] = x
            kinematics(model, data)
            evaluate(data, values, None)
            if squared_norm(values) <= squared_tolerance:
                return True
            if iteration == max_iterations:
                return False
            com_pos(model, data)
            evaluate(data, None, jacobian)
            if not update(x, values, jacobian, RIDGE):
                return False
        return False

    def h(self, X: npt.ArrayLike) -> np.ndarray:
        return self._values(self.kinematics.evaluate(X, jacobians=False))

    def jacobians(self, X: npt.ArrayLike) -> np.ndarray:
        return self._jacobians(self.kinematics.evaluate(X, jacobians=True))

    def value_and_jacobian(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kin = self.kinematics.evaluate(X, jacobians=True)
        return self._values(kin), self._jacobians(kin)


class EndEffectorOnPlane(RobotManifold):
    """The end effector on the plane n . p = c (l = 1).

    Args:
        kinematics: Its first site is the end effector.
        normal: Plane normal, shape (3,) (normalised here).
        offset: c [m].
    """

    def __init__(self, kinematics: Kinematics, normal: npt.ArrayLike = (0.0, 0.0, 1.0), offset: float = 0.3) -> None:
        normal = np.asarray(normal, dtype=np.float64)
        if normal.shape != (3,) or not np.linalg.norm(normal) > 0:
            raise InvalidOption(f"The plane normal must be a non-zero 3-vector, got {normal!r}.")
        super().__init__(kinematics, 1, "ee-on-plane")
        self.normal = normal / np.linalg.norm(normal)
        self.offset = float(offset)

    def _evaluate_one(self, data, values, jacobian) -> None:
        if values is not None:
            values[0] = float(self.normal @ data.site_xpos[self.kinematics.site_ids[0]]) - self.offset
        if jacobian is not None:
            jacobian[0, :] = self.normal @ self._site_jacobian(data)[0]

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        return (kin.positions[:, 0] @ self.normal - self.offset)[:, None]

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        return np.einsum("k,nkd->nd", self.normal, kin.jacp[:, 0])[:, None, :]


class EndEffectorUpright(RobotManifold):
    """The end effector's z-axis straight up (carrying a cup upright): h = upright_residual(z) (l = 2)."""

    def __init__(self, kinematics: Kinematics) -> None:
        super().__init__(kinematics, 2, "ee-upright")

    def _evaluate_one(self, data, values, jacobian) -> None:
        xmat = data.site_xmat[self.kinematics.site_ids[0]]
        if values is not None:
            _kernels.upright_values(xmat, values)
        if jacobian is not None:
            _kernels.upright_jacobian(xmat, self._site_jacobian(data)[1], self.ambient_dim, jacobian)

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        return upright_residual(kin.rotations[:, 0, :, 2])

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        z = kin.rotations[:, 0, :, 2]
        return upright_jacobian(z, axis_jacobian(z, kin.jacr[:, 0]))


class EndEffectorAtPoint(RobotManifold):
    """The end effector at a fixed position, any orientation: h = p - point (l = 3).

    Args:
        kinematics: Its first site is the end effector.
        point: Target position, shape (3,) [m].
        name: Report name (e.g. ``"grasp"``, ``"place"``).
    """

    def __init__(self, kinematics: Kinematics, point: npt.ArrayLike, name: str = "ee-at-point") -> None:
        point = np.asarray(point, dtype=np.float64)
        if point.shape != (3,) or not np.isfinite(point).all():
            raise InvalidOption(f"The target point must be a finite 3-vector, got {point!r}.")
        super().__init__(kinematics, 3, name)
        self.point = point

    def _evaluate_one(self, data, values, jacobian) -> None:
        if values is not None:
            values[:] = data.site_xpos[self.kinematics.site_ids[0]] - self.point
        if jacobian is not None:
            jacobian[:, :] = self._site_jacobian(data)[0]

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        return kin.positions[:, 0] - self.point

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        return kin.jacp[:, 0].copy()


class Handover(RobotManifold):
    """The arm holds the object upright where the mobile robot's tray takes it (l = 5).

    ``h = [p_ee - p_tray (3), upright_residual(z_ee) (2)]`` over q = (6 arm joints, base x, base y).

    Args:
        kinematics: Sites ``("ee", "tray")`` of the ``handover`` scene, in that order.
    """

    def __init__(self, kinematics: Kinematics) -> None:
        if len(kinematics.site_ids) != 2:
            raise InvalidOption("Handover needs a Kinematics of the two sites ('ee', 'tray').")
        super().__init__(kinematics, 5, "handover")

    def _evaluate_one(self, data, values, jacobian) -> None:
        hand, tray = self.kinematics.site_ids
        if values is not None:
            values[:3] = data.site_xpos[hand] - data.site_xpos[tray]
            _kernels.upright_values(data.site_xmat[hand], values[3:])
        if jacobian is not None:
            jacp_tray = self._site_jacobian(data, 1)[0].copy()
            jacp_hand, jacr_hand = self._site_jacobian(data, 0)
            jacobian[:3, :] = jacp_hand - jacp_tray
            _kernels.upright_jacobian(data.site_xmat[hand], jacr_hand, self.ambient_dim, jacobian[3:])

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        offset = kin.positions[:, 0] - kin.positions[:, 1]
        return np.concatenate([offset, upright_residual(kin.rotations[:, 0, :, 2])], axis=1)

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        z = kin.rotations[:, 0, :, 2]
        position = kin.jacp[:, 0] - kin.jacp[:, 1]
        return np.concatenate([position, upright_jacobian(z, axis_jacobian(z, kin.jacr[:, 0]))], axis=1)


class TiltCone(Inequality):
    """The end effector's z-axis within a cone about the vertical: ||upright_residual(z)|| <= tolerance.

    ``||upright_residual(z)|| = 2 tan(theta / 2)``, so the default tolerance 0.1 allows a tilt theta
    up to 5.72 degrees. ``h`` is the violation ``max(0, ||upright_residual(z)|| - tolerance)`` (l = 1).

    Args:
        kinematics: Its first site is the end effector.
        tolerance: Largest admissible ``||upright_residual||`` (> 0).
    """

    def __init__(self, kinematics: Kinematics, tolerance: float = 0.1) -> None:
        if not tolerance > 0:
            raise InvalidOption(f"The tilt tolerance must be > 0, got {tolerance}.")
        super().__init__(kinematics.ambient_dim, 1, "tilt-cone")
        self.kinematics = kinematics
        self.tolerance = float(tolerance)

    @property
    def max_tilt(self) -> float:
        """The largest admissible angle between z and the vertical [rad]."""
        return 2.0 * np.arctan(self.tolerance / 2.0)

    def g(self, X: np.ndarray) -> np.ndarray:
        kin = self.kinematics.evaluate(X, jacobians=False)
        return (np.linalg.norm(upright_residual(kin.rotations[:, 0, :, 2]), axis=1) - self.tolerance)[:, None]

    def g_jacobians(self, X: np.ndarray) -> np.ndarray:
        kin = self.kinematics.evaluate(X, jacobians=True)
        z = kin.rotations[:, 0, :, 2]
        residual = upright_residual(z)
        norm = np.maximum(np.linalg.norm(residual, axis=1), 1e-300)
        jacobian = upright_jacobian(z, axis_jacobian(z, kin.jacr[:, 0]))
        return np.einsum("nk,nkd->nd", residual / norm[:, None], jacobian)[:, None, :]


def inverse_kinematics(
    kinematics: Kinematics,
    initial: npt.ArrayLike,
    position: npt.ArrayLike | None = None,
    upright: bool = False,
    tol: float = 1e-12,
) -> np.ndarray:
    """A configuration near ``initial`` with the end effector at ``position`` and/or upright.

    Gauss-Newton from ``initial`` (so the branch, elbow up or down, is the one ``initial`` is in).

    Args:
        kinematics: Its first site is the end effector.
        initial: Start of the iteration, shape (d,).
        position: Target of the site, shape (3,) [m], or None for any position.
        upright: Also make the site's z-axis straight up.
        tol: Required residual norm.

    Returns:
        The configuration, shape (d,).

    Raises:
        InvalidOption: Nothing asked for, or the iteration did not reach ``tol`` (unreachable target).
    """
    if position is None and not upright:
        raise InvalidOption("inverse_kinematics needs a position, upright=True, or both.")
    target = None if position is None else np.asarray(position, dtype=np.float64)

    def value_and_jacobian(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kin = kinematics.evaluate(X, jacobians=True)
        values, jacobians = [], []
        if target is not None:
            values.append(kin.positions[:, 0] - target)
            jacobians.append(kin.jacp[:, 0])
        if upright:
            z = kin.rotations[:, 0, :, 2]
            values.append(upright_residual(z))
            jacobians.append(upright_jacobian(z, axis_jacobian(z, kin.jacr[:, 0])))
        return np.concatenate(values, axis=1), np.concatenate(jacobians, axis=1)

    X, converged = project_points(
        value_and_jacobian, np.asarray(initial, dtype=np.float64)[None], tol=tol, max_iter=200
    )
    if not converged[0]:
        raise InvalidOption(
            f"No configuration near {np.round(initial, 3).tolist()} puts the end effector at "
            f"{None if target is None else target.tolist()} (upright={upright}): the target is out of reach."
        )
    return X[0]
