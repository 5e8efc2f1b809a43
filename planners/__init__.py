"""Sequential manifold planning on OMPL.

``MujocoValidityChecker`` lives with the scenes it checks, in :mod:`problems.validity`; it is
re-exported here as ``planners.MujocoValidityChecker``.
"""

from problems.validity import MujocoValidityChecker

from .constraint_stack import StackedConstraint
from .goal_regions import IntersectionGoal, sample_intersection
from .learned_stages import constraints_with_model
from .options import SMPOptions
from .smp import PlanResult, SequentialManifoldPlanner, StageResult, plan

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
