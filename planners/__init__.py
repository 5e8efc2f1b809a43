"""Sequential manifold planning on OMPL, and MuJoCo state validity checking."""

from .constraint_stack import StackedConstraint
from .goal_regions import IntersectionGoal, sample_intersection
from .learned_stages import constraints_with_model
from .options import SMPOptions
from .smp import PlanResult, SequentialManifoldPlanner, StageResult, plan
from .validity import MujocoValidityChecker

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
