"""Sequential manifold planning on OMPL.

``MujocoValidityChecker`` lives with the scenes it checks, in :mod:`problems.validity`; it is
re-exported here as ``planners.MujocoValidityChecker``, imported on first use: planning a point
problem (the hourglass) then never imports MuJoCo.
"""

from typing import TYPE_CHECKING

from .constraint_stack import StackedConstraint
from .goal_regions import IntersectionGoal, sample_intersection
from .learned_stages import constraints_with_model
from .options import SMPOptions
from .smp import PlanResult, SequentialManifoldPlanner, StageResult, plan

if TYPE_CHECKING:
    from problems.validity import MujocoValidityChecker

__all__ = [
    "IntersectionGoal",
    "MujocoValidityChecker",
    "PlanResult",
    "SMPOptions",
    "SequentialManifoldPlanner",
    "StackedConstraint",
    "StageResult",
    "constraints_with_model",
    "plan",
    "sample_intersection",
]


def __getattr__(name: str):
    if name == "MujocoValidityChecker":
        from problems.validity import MujocoValidityChecker

        globals()[name] = MujocoValidityChecker
        return MujocoValidityChecker
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
