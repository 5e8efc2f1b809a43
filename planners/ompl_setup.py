"""Building the OMPL objects of one SMP stage: the constrained space, the planner, paths as arrays."""

from __future__ import annotations

import numpy as np
import ompl.base as ob
import ompl.geometric as og

from learned_constraints.exceptions import unknown_name_error

PLANNERS = {
    "rrtstar": og.RRTstar,
    "informedrrtstar": og.InformedRRTstar,
    "rrtconnect": og.RRTConnect,
}


def projected_space(
    constraint: ob.Constraint, lower: np.ndarray, upper: np.ndarray, delta: float
) -> tuple[ob.ProjectedStateSpace, ob.ConstrainedSpaceInformation]:
    """A ProjectedStateSpace of ``constraint`` inside the box [lower, upper] (both shape (d,))."""
    ambient = ob.RealVectorStateSpace(len(lower))
    bounds = ob.RealVectorBounds(len(lower))
    for i, (low, high) in enumerate(zip(lower, upper)):
        bounds.setLow(i, float(low))
        bounds.setHigh(i, float(high))
    ambient.setBounds(bounds)
    space = ob.ProjectedStateSpace(ambient, constraint)
    space.setDelta(float(delta))
    return space, ob.ConstrainedSpaceInformation(space)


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
    state.copy(np.ascontiguousarray(x, dtype=np.float64))
    return state


def state_to_array(state, dim: int) -> np.ndarray:
    """An OMPL state's d coordinates, shape (d,)."""
    return np.fromiter((state[i] for i in range(dim)), dtype=np.float64, count=dim)


def path_to_array(path: og.PathGeometric, dim: int) -> np.ndarray:
    """A geometric path's states, shape (M, d)."""
    return np.array([state_to_array(path.getState(i), dim) for i in range(path.getStateCount())]).reshape(-1, dim)


def polyline_length(points: np.ndarray) -> float:
    """Sum of the chord lengths of points, shape (M, d)."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0
