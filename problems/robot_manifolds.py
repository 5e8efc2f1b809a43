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

import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import InvalidOption

from .analytic.base import AnalyticManifold
from .inequalities import Inequality
from .robots import Kinematics, SiteKinematics, axis_jacobian


def upright_residual(z: np.ndarray) -> np.ndarray:
    """Stereographic coordinates of unit vectors: z (..., 3) -> 2 (z_x, z_y) / (1 + z_z), shape (..., 2)."""
    denominator = np.maximum(1.0 + z[..., 2], 1e-12)
    return 2.0 * z[..., :2] / denominator[..., None]


def upright_jacobian(z: np.ndarray, z_jacobian: np.ndarray) -> np.ndarray:
    """d(upright_residual)/dq from z (..., 3) and dz/dq (..., 3, d) -> (..., 2, d)."""
    denominator = np.maximum(1.0 + z[..., 2], 1e-12)[..., None, None]
    return 2.0 * z_jacobian[..., :2, :] / denominator - 2.0 * z[..., :2, None] * z_jacobian[..., 2:3, :] / denominator**2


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

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        raise NotImplementedError

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        raise NotImplementedError

    def _one(self, x: np.ndarray, jacobians: bool) -> SiteKinematics:
        n_sites = len(self.kinematics.site_ids)
        if jacobians:
            parts = [self.kinematics.pose_and_jacobian(x, s) for s in range(n_sites)]
            return SiteKinematics(*(np.stack([part[i] for part in parts])[None] for i in range(4)))
        parts = [self.kinematics.pose(x, s) for s in range(n_sites)]
        return SiteKinematics(*(np.stack([part[i] for part in parts])[None] for i in range(2)))

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        out[:] = self._values(self._one(x, jacobians=False))[0]

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        out[:, :] = self._jacobians(self._one(x, jacobians=True))[0]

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

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        return (kin.positions[:, 0] @ self.normal - self.offset)[:, None]

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        return np.einsum("k,nkd->nd", self.normal, kin.jacp[:, 0])[:, None, :]


class EndEffectorUpright(RobotManifold):
    """The end effector's z-axis straight up (carrying a cup upright): h = upright_residual(z) (l = 2)."""

    def __init__(self, kinematics: Kinematics) -> None:
        super().__init__(kinematics, 2, "ee-upright")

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
