"""A sequential manifold planning problem: bounds, a sequence of stages, start, goal, free space.

Each stage plans on its own constraint (an ``ompl.base.Constraint``: an analytic manifold, a
learned model, or one of your own), or on the whole box when it has none (free motion). The robot moves in stage 0
from ``start`` until it reaches the constraint of stage 1, then in stage 1 until stage 2's, and
so on; the last stage ends at ``goal``. A stage may instead end at a configuration of its own
(``stage_goals``); a stage followed by a free stage must. Stage i has its own validity checker,
because the free space may change between stages (a grasped object moves with the hand). A
ground-truth manifold per stage is optional: it is used to check the endpoints and to score paths.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import ompl.base as ob

from learned_constraints.batched_constraint import check_constraint
from learned_constraints.exceptions import DimensionMismatch, InvalidOption

from .analytic.base import AnalyticManifold

ValidityFactory = Callable[..., object]
"""``factory(start=None)`` builds a fresh validity checker (``checker(state) -> bool``,
``checker.is_valid(q)``, ``checker.are_valid(Q)``) for a stage that begins at ``start`` (d,); with
``None`` each checked configuration counts as the stage's beginning (how transition points into it
are checked). The start matters where an object is grasped at it. A factory, so that every solve
and every worker process gets its own."""


@dataclass(frozen=True)
class Problem:
    """One planning task.

    Attributes:
        name: Registry name, e.g. ``"hourglass"``.
        lower: Lower bounds of the configuration space, shape (d,).
        upper: Upper bounds, shape (d,).
        manifolds: The ground-truth manifold of each stage, in order; ``None`` where there is
            none (a free stage, or a constraint known only from demonstrations).
        start: Start configuration on the first stage's constraint, shape (d,).
        goal: Goal configuration on the last stage's constraint, shape (d,).
        validity: One validity-checker factory per stage.
        learnable: Index of the stage whose manifold a learned model may replace (``None``: none).
        dataset: Name of the dataset (``learned-constraints dataset NAME``) that samples it.
        description: One line for humans.
        tolerance: Largest ||h|| at which start and goal count as on their manifolds.
        stage_names: A label per stage (default: the manifolds' names).
        plot: ``plot(problem, plan_result, png_path)`` draws a plan (robots render with MuJoCo);
            ``None`` uses the 3-D matplotlib picture of point problems.
        constraints: The constraint each stage plans on, ``None`` for a free stage; empty: the
            ground-truth manifolds. Any ``ob.Constraint``: a learned one, an analytic manifold, or a
            plain one of your own with only ``function`` and ``jacobian`` (the planner derives its
            batched methods, see :func:`~learned_constraints.batched_constraint.as_batched_constraint`).
        stage_goals: Per stage, a configuration (d,) at which it ends, or ``None`` (it ends where
            the next stage's constraint begins; the last at ``goal``); empty: all ``None``.
    """

    name: str
    lower: np.ndarray
    upper: np.ndarray
    manifolds: tuple[AnalyticManifold | None, ...]
    start: np.ndarray
    goal: np.ndarray
    validity: tuple[ValidityFactory, ...]
    learnable: int | None = None
    dataset: str = ""
    description: str = ""
    tolerance: float = 1e-6
    stage_names: tuple[str, ...] = field(default=())
    plot: Callable[[Problem, object, str], None] | None = None
    constraints: tuple[ob.Constraint | None, ...] = field(default=())
    stage_goals: tuple[np.ndarray | None, ...] = field(default=())

    def __post_init__(self) -> None:
        d = len(self.lower)
        for label, vector in (("upper", self.upper), ("start", self.start), ("goal", self.goal)):
            if np.shape(vector) != (d,):
                raise DimensionMismatch(f"Problem '{self.name}': {label} must have shape ({d},).")
        if np.any(np.asarray(self.lower) >= np.asarray(self.upper)):
            raise InvalidOption(f"Problem '{self.name}': every lower bound must be below its upper bound.")
        n_stages = len(self.manifolds)
        if not n_stages:
            raise InvalidOption(f"Problem '{self.name}' needs at least one stage.")
        for manifold in self.manifolds:
            if manifold is not None and manifold.ambient_dim != d:
                raise DimensionMismatch(
                    f"Problem '{self.name}': manifold {manifold.name} has d={manifold.ambient_dim}, bounds have d={d}."
                )
        for label, per_stage in (
            ("validity checker", self.validity),
            ("name", self.stage_names or self.manifolds),
            ("constraint", self.constraints or self.manifolds),
            ("stage goal", self.stage_goals or self.manifolds),
        ):
            if len(per_stage) != n_stages:
                raise InvalidOption(f"Problem '{self.name}': give one {label} per stage ({n_stages}).")
        if not self.constraints and any(manifold is None for manifold in self.manifolds):
            raise InvalidOption(f"Problem '{self.name}': a stage without a ground truth needs its constraint.")
        for name, constraint in zip(self.names_of_stages(), self.constraints):
            if constraint is not None:
                check_constraint(constraint, f"Problem '{self.name}': the constraint of stage '{name}'", free=True)
        for goal in self.stage_goals:
            if goal is not None and np.shape(goal) != (d,):
                raise DimensionMismatch(f"Problem '{self.name}': every stage goal must have shape ({d},).")
        if self.learnable is not None and not 0 <= self.learnable < n_stages:
            raise InvalidOption(f"Problem '{self.name}': learnable must index a stage.")

    @property
    def ambient_dim(self) -> int:
        """d, the ambient dimension (the dimension of the bounds)."""
        return len(self.lower)

    @property
    def n_stages(self) -> int:
        """Number of manifolds in the sequence."""
        return len(self.manifolds)

    def names_of_stages(self) -> tuple[str, ...]:
        """A label per stage (its manifold's name unless given)."""
        return self.stage_names or tuple(
            f"stage {index}" if manifold is None else manifold.name for index, manifold in enumerate(self.manifolds)
        )

    def stage_constraints(self) -> tuple[ob.Constraint | None, ...]:
        """What each stage plans on: ``constraints``, or the ground-truth manifolds."""
        return self.constraints or self.manifolds

    def stage_goal(self, index: int) -> np.ndarray | None:
        """The configuration at which stage ``index`` ends, if it has one (the last: ``goal``)."""
        if index == self.n_stages - 1:
            return self.goal
        return self.stage_goals[index] if self.stage_goals else None

    def with_endpoints(self, start: Sequence[float] | None = None, goal: Sequence[float] | None = None) -> Problem:
        """A copy with another start and/or goal, e.g. for a user's own query."""
        return replace(
            self,
            start=self.start if start is None else np.asarray(start, dtype=np.float64),
            goal=self.goal if goal is None else np.asarray(goal, dtype=np.float64),
        )
