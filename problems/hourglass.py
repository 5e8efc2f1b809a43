"""The papers' hourglass task: paraboloid, unit sphere, inverted paraboloid (their planning experiment).

Start (1.5, 1.5, 2.75) on z = 0.5 (x^2 + y^2) + 0.5, then the unit sphere, then
z = -0.5 (x^2 + y^2) - 0.5 to the goal (-1.5, -1.5, -2.75); x, y in [-2, 2], z in [-4, 4].
The shortest path on the surfaces is 7.516 long. ``hourglass-obstacles`` adds walls on both
paraboloids and a band around the sphere's equator with one gap, which force detours.
"""

from __future__ import annotations

import numpy as np

from .analytic import Paraboloid, Sphere
from .point_scene import Box, PointSceneValidity
from .problem import Problem

LOWER = np.array([-2.0, -2.0, -4.0])
UPPER = np.array([2.0, 2.0, 4.0])
START = np.array([1.5, 1.5, 2.75])
GOAL = np.array([-1.5, -1.5, -2.75])
POINT_RADIUS = 0.02


def _equator_band_with_gap(gap_azimuth: float, n_segments: int = 16) -> list[Box]:
    """Boxes ringing the sphere's equator (|z| < 0.12) except one segment at ``gap_azimuth`` [rad]."""
    boxes = []
    for k in range(n_segments):
        azimuth = 2 * np.pi * k / n_segments
        if abs(np.angle(np.exp(1j * (azimuth - gap_azimuth)))) < np.pi / n_segments:
            continue
        center = (1.0 * np.cos(azimuth), 1.0 * np.sin(azimuth), 0.0)
        boxes.append(Box(center=tuple(map(float, center)), half_size=(0.25, 0.25, 0.12)))
    return boxes


def hourglass_obstacles() -> list[Box]:
    """Walls across the straight descents on both paraboloids, and the equator band."""
    walls = [
        # On the upper paraboloid, a wall between the start and the sphere (radius 1.0-1.8).
        Box(center=(0.95, 0.95, 1.6), half_size=(0.45, 0.45, 0.9)),
        # On the lower paraboloid, the mirror image guarding the goal.
        Box(center=(-0.95, -0.95, -1.6), half_size=(0.45, 0.45, 0.9)),
    ]
    return walls + _equator_band_with_gap(gap_azimuth=-np.pi / 2)


def _hourglass(name: str, obstacles: list[Box], description: str) -> Problem:
    validity = PointSceneValidity(obstacles, POINT_RADIUS, LOWER, UPPER)
    return Problem(
        name=name,
        lower=LOWER,
        upper=UPPER,
        manifolds=(Paraboloid(0.5, 0.5), Sphere((0.0, 0.0, 0.0), 1.0), Paraboloid(-0.5, -0.5)),
        start=START,
        goal=GOAL,
        validity=(validity, validity, validity),
        learnable=1,
        dataset="sphere",
        description=description,
        stage_names=("upper paraboloid", "sphere", "lower paraboloid"),
    )


def hourglass() -> Problem:
    """The paper's hourglass, without obstacles."""
    return _hourglass("hourglass", [], "paraboloid -> unit sphere -> paraboloid, no obstacles")


def hourglass_with_obstacles() -> Problem:
    """The hourglass with walls on the paraboloids and a gapped band around the sphere."""
    return _hourglass(
        "hourglass-obstacles",
        hourglass_obstacles(),
        "paraboloid -> unit sphere -> paraboloid, walls and an equator band with one gap",
    )
