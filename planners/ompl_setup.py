"""Building the OMPL objects of one SMP stage: the constrained space, the planner, paths as arrays."""

from __future__ import annotations

import numpy as np
import ompl.base as ob
import ompl.geometric as og

from learned_constraints.batched_constraint import data_support
from learned_constraints.exceptions import unknown_name_error

PLANNERS = {
    "rrtstar": og.RRTstar,
    "informedrrtstar": og.InformedRRTstar,
    "rrtconnect": og.RRTConnect,
}


def _box_space(lower: np.ndarray, upper: np.ndarray) -> ob.RealVectorStateSpace:
    ambient = ob.RealVectorStateSpace(len(lower))
    bounds = ob.RealVectorBounds(len(lower))
    for i, (low, high) in enumerate(zip(lower, upper)):
        bounds.setLow(i, float(low))
        bounds.setHigh(i, float(high))
    ambient.setBounds(bounds)
    return ambient


def projected_space(
    constraint: ob.Constraint, lower: np.ndarray, upper: np.ndarray, delta: float
) -> tuple[ob.ProjectedStateSpace, ob.ConstrainedSpaceInformation]:
    """A ProjectedStateSpace of ``constraint`` inside the box [lower, upper] (both shape (d,)).

    A learned constraint is told the box (its
    :meth:`~learned_constraints.batched_constraint.DataSupport.set_bounds`), so that its projections
    retry what lands outside it."""
    data_support(constraint).set_bounds(lower, upper)
    space = ob.ProjectedStateSpace(_box_space(lower, upper), constraint)
    space.setDelta(float(delta))
    return space, ob.ConstrainedSpaceInformation(space)


def free_space(
    lower: np.ndarray, upper: np.ndarray, delta: float
) -> tuple[ob.RealVectorStateSpace, ob.SpaceInformation]:
    """The box [lower, upper] (both shape (d,)) for free motion, motions checked every ``delta``."""
    space = _box_space(lower, upper)
    space.setLongestValidSegmentFraction(float(delta) / space.getMaximumExtent())
    return space, ob.SpaceInformation(space)


def make_planner(name: str, space_information: ob.SpaceInformation, planner_range: float, goal_bias: float):
    """An OMPL planner by registry name, with its range and goal bias set."""
    if name not in PLANNERS:
        raise unknown_name_error("planner", name, PLANNERS)
    planner = PLANNERS[name](space_information)
    planner.setRange(float(planner_range))
    if hasattr(planner, "setGoalBias"):
        planner.setGoalBias(float(goal_bias))
    return planner


def state_from_array(space_information: ob.SpaceInformation, x: np.ndarray):
    """A new OMPL state holding x, shape (d,)."""
    state = space_information.allocState()
    write_state(state, x)
    return state


def write_state(state, x: np.ndarray) -> None:
    """Write x (d,) into an OMPL state: a constrained space's (``copy``) or a plain vector's (items)."""
    if hasattr(state, "copy"):
        state.copy(np.ascontiguousarray(x, dtype=np.float64))
    else:
        for i, value in enumerate(x):
            state[i] = float(value)


def state_to_array(state, dim: int) -> np.ndarray:
    """An OMPL state's d coordinates, shape (d,)."""
    return np.fromiter((state[i] for i in range(dim)), dtype=np.float64, count=dim)


def path_to_array(path: og.PathGeometric, dim: int) -> np.ndarray:
    """A geometric path's states, shape (M, d)."""
    return np.array([state_to_array(path.getState(i), dim) for i in range(path.getStateCount())]).reshape(-1, dim)


def array_to_path(space_information: ob.SpaceInformation, vertices: np.ndarray) -> og.PathGeometric:
    """A geometric path through the states vertices, shape (K, d)."""
    path = og.PathGeometric(space_information)
    for x in vertices:
        path.append(state_from_array(space_information, x))
    return path


def motion_checker(space_information: ob.SpaceInformation, dim: int):
    """``check(a (d,), b (d,)) -> bool``: OMPL's motion validator on the space (set up, with a checker)."""
    a, b = space_information.allocState(), space_information.allocState()

    def check(x: np.ndarray, y: np.ndarray) -> bool:
        write_state(a, x)
        write_state(b, y)
        return bool(space_information.checkMotion(a, b))

    return check


def shortcutter(space_information: ob.SpaceInformation, dim: int):
    """``shorten(vertices (K, d)) -> (K', d)``: OMPL's vertex reduction (valid motions between
    non-adjacent vertices replace the vertices between them), same endpoints. (OMPL 2.0.1's
    ``ropeShortcutPath`` never returned on a constrained space.)"""
    simplifier = og.PathSimplifier(space_information)

    def shorten(vertices: np.ndarray) -> np.ndarray:
        path = array_to_path(space_information, vertices)
        simplifier.reduceVertices(path)
        return path_to_array(path, dim)

    return shorten


def polyline_length(points: np.ndarray) -> float:
    """Sum of the chord lengths of points, shape (M, d)."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0
