"""MuJoCo scenes for the point problems: the robot is a small sphere on three slide joints.

Collision checking of a point problem is then the same MuJoCo checker as for the arms.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from .validity import MujocoValidityChecker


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


def point_scene_xml(obstacles: Sequence[Box], radius: float, lower: np.ndarray, upper: np.ndarray) -> str:
    """MJCF of a point robot (sphere of ``radius``) with slide joints x, y, z and box obstacles."""
    boxes = "\n".join(
        f'    <geom name="obstacle{i}" type="box" pos="{b.center[0]} {b.center[1]} {b.center[2]}" '
        f'size="{b.half_size[0]} {b.half_size[1]} {b.half_size[2]}" contype="2" conaffinity="1" rgba="0.8 0.3 0.3 1"/>'
        for i, b in enumerate(obstacles)
    )
    joints = "\n".join(
        f'      <joint name="{axis}" type="slide" axis="{v}" range="{lo} {hi}" limited="true"/>'
        for axis, v, lo, hi in zip("xyz", ("1 0 0", "0 1 0", "0 0 1"), lower, upper)
    )
    return f"""<mujoco model="point">
  <option gravity="0 0 0"/>
  <worldbody>
{boxes}
    <body name="point">
{joints}
      <geom name="point" type="sphere" size="{radius}" contype="1" conaffinity="2" rgba="0.2 0.4 0.9 1"/>
    </body>
  </worldbody>
</mujoco>
"""


class PointSceneValidity:
    """Factory of MuJoCo validity checkers for a point among boxes (one new checker per call)."""

    def __init__(self, obstacles: Sequence[Box], radius: float, lower: np.ndarray, upper: np.ndarray) -> None:
        self.obstacles = tuple(obstacles)
        self.radius = float(radius)
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self._model = mujoco.MjModel.from_xml_string(
            point_scene_xml(self.obstacles, self.radius, self.lower, self.upper)
        )

    def __call__(self) -> MujocoValidityChecker:
        return MujocoValidityChecker(self._model, lower=self.lower, upper=self.upper)
