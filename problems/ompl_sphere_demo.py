"""The conditions of OMPL's ``demos/ConstrainedPlanningSphere.py``, posed with OMPL's own classes.

The unit sphere in the box [-2, 2]^3, start (0, 0, -1) and goal (0, 0, 1) as given (never projected
onto the constraint), the constraint's tolerance left at OMPL's default, three walls each passable
through one slot, RRTConnect, and the projected (PJ), atlas (AT) or tangent-bundle (TB) space. A
constraint that solves here is a drop-in for a hand-written one in OMPL users' code.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou

START, GOAL = (0.0, 0.0, -1.0), (0.0, 0.0, 1.0)
BOX_HALF_WIDTH = 2.0
SPACES = {
    "PJ": (ob.ProjectedStateSpace, ob.ConstrainedSpaceInformation),
    "AT": (ob.AtlasStateSpace, ob.ConstrainedSpaceInformation),
    "TB": (ob.TangentBundleStateSpace, ob.TangentBundleSpaceInformation),
}
"""The demo's ``-s`` choices: the constrained state space and the space information it needs."""


class SphereConstraint(ob.Constraint):
    """The demo's analytic constraint: ||x|| - 1 on R^3, in numpy."""

    def __init__(self) -> None:
        super().__init__(3, 1)

    def function(self, x, out) -> None:
        out[0] = np.linalg.norm(x) - 1.0

    def jacobian(self, x, out) -> None:
        out[0, :] = x / np.linalg.norm(x)


def walls(state) -> bool:
    """Valid outside three bands about z = -0.7, 0 and 0.7, each passable through a slot 0.1 wide."""
    x, y, z = state[0], state[1], state[2]
    if -0.8 < z < -0.6:
        return bool(abs(y) < 0.05 and x > 0)
    if -0.1 < z < 0.1:
        return bool(abs(x) < 0.05 and y < 0)
    if 0.6 < z < 0.8:
        return bool(abs(y) < 0.05 and x < 0)
    return True


@dataclass(frozen=True)
class DemoRun:
    """One solve of the demo's problem.

    Attributes:
        exact: OMPL found an exact solution (what the demo reports as solved).
        checked: Its path also passes ``check()`` (the demo only warns when it does not).
        seconds: Time of ``solve`` [s].
        path: The solution's states, shape (M, 3) (empty without a solution).
    """

    exact: bool
    checked: bool
    seconds: float
    path: np.ndarray


def solve_sphere_demo(constraint: ob.Constraint, space: str, time_limit: float = 5.0, seed: int = 0) -> DemoRun:
    """Plan the demo's problem on ``constraint`` as the demo does (its ``-p RRTConnect``).

    Args:
        constraint: Any ``ob.Constraint`` with ambient dimension 3; its tolerance is not changed.
        space: ``"PJ"``, ``"AT"`` or ``"TB"``.
        time_limit: Planning time [s] (the demo's ``--time``, 5 by default).
        seed: OMPL's random seed.

    Returns:
        The :class:`DemoRun`.
    """
    ou.RNG.setSeed(seed)
    ambient = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    bounds.setLow(-BOX_HALF_WIDTH)
    bounds.setHigh(BOX_HALF_WIDTH)
    ambient.setBounds(bounds)
    space_type, information_type = SPACES[space]
    constrained = space_type(ambient, constraint)
    si = information_type(constrained)
    constrained.setup()
    start, goal = constrained.allocState(), constrained.allocState()
    start.copy(list(START))
    goal.copy(list(GOAL))
    if space != "PJ":
        constrained.anchorChart(start)
        constrained.anchorChart(goal)
    setup = og.SimpleSetup(si)
    setup.setStartAndGoalStates(start, goal)
    setup.setStateValidityChecker(walls)
    planner = og.RRTConnect(si)
    if space != "PJ":
        planner.setRange(constrained.getRho_s())
    setup.setPlanner(planner)
    started = time.perf_counter()
    status = setup.solve(time_limit)
    seconds = time.perf_counter() - started
    if not setup.haveSolutionPath():
        return DemoRun(exact=False, checked=False, seconds=seconds, path=np.zeros((0, 3)))
    path = setup.getSolutionPath()
    states = np.array([[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())])
    exact = bool(status == ob.PlannerStatus.EXACT_SOLUTION)
    return DemoRun(exact=exact, checked=exact and bool(path.check()), seconds=seconds, path=states)
