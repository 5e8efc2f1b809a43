"""Constraints on a robot's end effector, computed by MuJoCo forward kinematics.

Each equality constraint is an :class:`~problems.analytic.base.AnalyticManifold` (an
``ompl.base.Constraint`` with ``function``/``jacobian``/``project`` for one state, and batched
``h(X)`` / ``jacobians(X)``). The batches come from MuJoCo (Jacobians from ``mj_jacSite``); OMPL's
one-state callbacks from compiled kernels of the same h on the sites' poses. ``tests/problems``
checks the Jacobians against finite differences and the kernels against MuJoCo.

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

from learned_constraints.constraint.compiled_mlp import (
    NOT_CONVERGED,
    OK,
    ConstraintKernels,
    JittedFunction,
    feature_function_kernels,
)
from learned_constraints.exceptions import DimensionMismatch, InvalidData, InvalidOption
from learned_constraints.kinematic_features import KinematicFeatures
from learned_constraints.newton import project_points

from .analytic.base import AnalyticManifold
from .inequalities import Inequality
from .robots import Kinematics, SiteKinematics, axis_jacobian

SITE_CONSTRAINT = JittedFunction("problems._kernels", "site_constraint")
"""The numba function of site poses every robot constraint compiles (``problems._kernels.site_constraint``)."""
ON_PLANE, UPRIGHT, AT_POINT, HANDOVER = 0, 1, 2, 3
"""The codes of ``on_plane``, ``upright``, ``at_point`` and ``handover`` (``problems._kernels``) in
:data:`SITE_CONSTRAINT`'s first parameter."""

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
    """Base class: h from the poses of the sites of a :class:`~problems.robots.Kinematics`.

    Subclasses implement ``_values(kin)`` -> (N, l) and ``_jacobians(kin)`` -> (N, l, d) from a
    :class:`~problems.robots.SiteKinematics` (batches, by MuJoCo: the ground truth), and ``_feature_function()``,
    the same h as a numba function of the site poses with its parameters. OMPL's callbacks
    (``function``, ``jacobian`` and ``project``, Newton in one call) run that function through
    the compiled kernels of a learned constraint
    (:func:`~learned_constraints.constraint.compiled_mlp.feature_function_kernels`), built on the first call
    and cached on disk across processes.

    Args:
        kinematics: The robot's kinematics, with the sites the subclass reads.
        codim: l, the number of constraints.
        name: Report name.
    """

    def __init__(self, kinematics: Kinematics, codim: int, name: str) -> None:
        super().__init__(kinematics.ambient_dim, codim, name)
        self.kinematics = kinematics
        self._kernels: ConstraintKernels | None = None
        self._kernel_arguments: tuple[np.ndarray, ...] = ()
        self._cache_x = np.full(kinematics.ambient_dim, np.nan)
        self._cache_h = np.zeros(codim)
        self._cache_J = np.zeros((codim, kinematics.ambient_dim))

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        raise NotImplementedError

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        raise NotImplementedError

    def _feature_function(self) -> tuple[JittedFunction, np.ndarray]:
        """``(function, parameters)``: h as a function of the sites' poses (see :mod:`problems._kernels`)."""
        raise NotImplementedError

    @property
    def kernels(self) -> ConstraintKernels:
        """The compiled OMPL callbacks of this constraint (imported from the kernel cache, or
        compiled on a machine's first use), built once per process; they take the one-point cache and the
        packed arrays of this constraint's kinematic chains and parameters last."""
        if self._kernels is None:
            model, d = self.kinematics.model, self.ambient_dim
            joints = [model.joint(j).name for j in range(model.njnt) if model.jnt_qposadr[j] < d]
            features = KinematicFeatures.from_model(model, joints, self.kinematics.site_names)
            function, parameters = self._feature_function()
            evaluator, self._kernels = feature_function_kernels(function, parameters, features, self.codim)
            self._kernel_arguments = (self._cache_x, self._cache_h, self._cache_J, evaluator.floats, evaluator.ints)
        return self._kernels

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        self._check(self.kernels.function(x, out, *self._kernel_arguments), x)

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        self._check(self.kernels.jacobian(x, out, *self._kernel_arguments), x)

    def project(self, x: np.ndarray) -> bool:
        """OMPL's projection, whole in one callback: the project's one Newton projection
        (:func:`learned_constraints.newton.point.project_point`) with OMPL's tolerance and iteration
        limit, x modified in place; whether ||h|| <= tolerance there."""
        status = self.kernels.project(x, self.getTolerance(), self.getMaxIterations(), *self._kernel_arguments)
        if status > NOT_CONVERGED:
            self._check(status, x)
        return status == OK

    def _check(self, status: int, x: np.ndarray) -> None:
        if status != OK:
            raise InvalidData(
                f"{self.name}: no value at the state {np.asarray(x).tolist()} (status {status}): a state needs "
                f"d={self.ambient_dim} finite joint values."
            )

    def h(self, X: npt.ArrayLike) -> np.ndarray:
        return self._values(self.kinematics.evaluate(X, jacobians=False))

    def jacobians(self, X: npt.ArrayLike) -> np.ndarray:
        return self._jacobians(self.kinematics.evaluate(X, jacobians=True))

    def value_and_jacobian(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X: (N, d) -> (h (N, l), J (N, l, d)) by the compiled kernels, as OMPL sees h (NaN rows for
        NaN or inf ones): the planners' and the datasets' batched projections make many calls on few
        points each, where MuJoCo's batches cost most per call. ``h`` and ``jacobians`` are MuJoCo's."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.ambient_dim:
            raise DimensionMismatch(f"Expected points of shape (N, {self.ambient_dim}) for {self.name}, got {X.shape}.")
        values, jacobians = np.empty((len(X), self.codim)), np.empty((len(X), self.codim, self.ambient_dim))
        kernels = self.kernels
        kernels.evaluate_many(X, values, jacobians, *self._kernel_arguments[3:])
        return values, jacobians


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

    def _feature_function(self) -> tuple[JittedFunction, np.ndarray]:
        return SITE_CONSTRAINT, np.r_[ON_PLANE, self.normal, self.offset]

    def _values(self, kin: SiteKinematics) -> np.ndarray:
        return (kin.positions[:, 0] @ self.normal - self.offset)[:, None]

    def _jacobians(self, kin: SiteKinematics) -> np.ndarray:
        return np.einsum("k,nkd->nd", self.normal, kin.jacp[:, 0])[:, None, :]


class EndEffectorUpright(RobotManifold):
    """The end effector's z-axis straight up (carrying a cup upright): h = upright_residual(z) (l = 2)."""

    def __init__(self, kinematics: Kinematics) -> None:
        super().__init__(kinematics, 2, "ee-upright")

    def _feature_function(self) -> tuple[JittedFunction, np.ndarray]:
        return SITE_CONSTRAINT, np.array([UPRIGHT, POLE])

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

    def _feature_function(self) -> tuple[JittedFunction, np.ndarray]:
        return SITE_CONSTRAINT, np.r_[AT_POINT, self.point]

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

    def _feature_function(self) -> tuple[JittedFunction, np.ndarray]:
        return SITE_CONSTRAINT, np.array([HANDOVER, POLE])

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
