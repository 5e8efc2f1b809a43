"""The point problems' scenes: the robot is a small sphere among axis-aligned boxes.

The checker is exact geometry: the sphere collides with a box when the distance from its centre
to the box is less than its radius. That is what MuJoCo's own sphere-box test decides on the same
scene (``tests/problems/test_point_scene.py`` builds it and compares the two on random points),
without a MuJoCo call per state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import DimensionMismatch
from learned_constraints.validation import check_samples


@dataclass(frozen=True)
class Box:
    """An axis-aligned box obstacle.

    Attributes:
        center: Centre, shape (3,).
        half_size: Half extents, shape (3,).
    """

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]

    def contains(self, X: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether points X, shape (N, 3), lie inside the box grown by ``margin``; (N,) bool."""
        offset = np.abs(X - np.asarray(self.center)) - np.asarray(self.half_size)
        return np.all(offset <= margin, axis=1)


class PointValidityChecker:
    """OMPL's state validity checker for a point robot among boxes (the interface of
    :class:`~problems.validity.MujocoValidityChecker`: ``is_valid``, ``are_valid``, a callable
    for OMPL states, ``n_checks``).

    One state is checked in plain Python on floats: faster than a MuJoCo ``mj_kinematics`` +
    ``mj_collision`` call on the same scene, and close to a numba kernel, whose import alone
    would outweigh the difference in a plan.

    Args:
        obstacles: The boxes.
        radius: The robot's radius [m].
        lower, upper: The box of allowed positions, shape (3,) each.
    """

    def __init__(self, obstacles: Sequence[Box], radius: float, lower: np.ndarray, upper: np.ndarray) -> None:
        self._boxes = tuple((*map(float, box.center), *map(float, box.half_size)) for box in obstacles)
        self._centers = np.array([box[:3] for box in self._boxes], dtype=np.float64).reshape(-1, 3)
        self._half_sizes = np.array([box[3:] for box in self._boxes], dtype=np.float64).reshape(-1, 3)
        self._squared_radius = float(radius) ** 2
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self._bounds = tuple(zip(map(float, self.lower), map(float, self.upper)))
        self.ambient_dim = 3
        self.n_checks = 0

    def _is_free(self, x: float, y: float, z: float) -> bool:
        (x_low, x_high), (y_low, y_high), (z_low, z_high) = self._bounds
        if not (x_low <= x <= x_high and y_low <= y <= y_high and z_low <= z <= z_high):  # NaN fails too
            return False
        for center_x, center_y, center_z, half_x, half_y, half_z in self._boxes:
            gap_x, gap_y, gap_z = abs(x - center_x) - half_x, abs(y - center_y) - half_y, abs(z - center_z) - half_z
            squared_distance = (
                (gap_x * gap_x if gap_x > 0.0 else 0.0)
                + (gap_y * gap_y if gap_y > 0.0 else 0.0)
                + (gap_z * gap_z if gap_z > 0.0 else 0.0)
            )
            if squared_distance < self._squared_radius:
                return False
        return True

    def is_valid(self, q: npt.ArrayLike) -> bool:
        """q: position, shape (3,). True when finite, inside the bounds and free of the boxes."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (3,):
            raise DimensionMismatch(f"A point robot's configuration has shape (3,), got {q.shape}.")
        self.n_checks += 1
        return self._is_free(float(q[0]), float(q[1]), float(q[2]))

    def are_valid(self, Q: npt.ArrayLike) -> np.ndarray:
        """Q: positions, shape (N, 3) -> (N,) bool (vectorised over the points)."""
        Q = check_samples(Q, ambient_dim=3, name="configurations")
        self.n_checks += len(Q)
        valid = np.all((Q >= self.lower) & (Q <= self.upper), axis=1)
        gaps = np.maximum(np.abs(Q[:, None, :] - self._centers[None]) - self._half_sizes[None], 0.0)  # (N, B, 3)
        return valid & np.all((gaps**2).sum(-1) >= self._squared_radius, axis=1)

    def __call__(self, state) -> bool:
        """OMPL's state validity callback: reads the state's three coordinates."""
        self.n_checks += 1
        return self._is_free(state[0], state[1], state[2])


class PointSceneValidity:
    """Factory of validity checkers for a point among boxes (one new checker per call)."""

    def __init__(self, obstacles: Sequence[Box], radius: float, lower: np.ndarray, upper: np.ndarray) -> None:
        self.obstacles = tuple(obstacles)
        self.radius = float(radius)
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)

    def __call__(self, start: np.ndarray | None = None) -> PointValidityChecker:
        return PointValidityChecker(self.obstacles, self.radius, self.lower, self.upper)
