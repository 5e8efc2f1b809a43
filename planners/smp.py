"""Sequential Manifold Planning (SMP) as a chain of OMPL solves on ProjectedStateSpace.

A task is a sequence of manifolds M_1 ... M_n. Stage i plans on M_i, from where stage i-1 ended,
to the intersection M_i ∩ M_{i+1} (the last stage ends at the goal). Each stage keeps several
transition points (RRTConnect: one per solve, several solves; RRT*: the tree's goal vertices),
best first by cost so far plus a straight-line lower bound of the rest; the next stage is solved
from each, and the cheapest chain wins. Stage paths are simplified by OMPL, the chain's transition
points slid along their intersections (:mod:`planners.transitions`), and the paths interpolated on
their manifolds and joined.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou

from learned_constraints.batched_constraint import BatchedConstraint, as_batched_constraint, data_support
from learned_constraints.exceptions import DimensionMismatch, InvalidOption
from problems.problem import Problem

from .constraint_stack import StackedConstraint
from .goal_regions import IntersectionGoal, near_every_data, sample_intersection
from .ompl_setup import (
    array_to_path,
    free_space,
    make_planner,
    motion_checker,
    path_to_array,
    polyline_length,
    projected_space,
    shortcutter,
    state_from_array,
    state_to_array,
)
from .options import SMPOptions
from .transitions import StagePath, slide_transitions

SIBLING_FACTOR = 5
"""Once one solve of a stage has succeeded, each further solve of the stage (from another kept end,
or again for another transition point) stops after this many times the validity checks of the
cheapest success so far, or after :data:`SIBLING_CHECKS` if that is more."""
SIBLING_CHECKS = 500
"""The least validity checks a further solve of a stage is given (see :data:`SIBLING_FACTOR`)."""


@dataclass
class StageResult:
    """What one stage of the chosen plan did.

    Attributes:
        name: The stage's label.
        solved: Whether it reached its goal (the next manifold, or the final goal).
        time_s: Planning time of all of this stage's solves [s].
        n_solves: Planner solves run for this stage (RRT*: one per kept candidate start; RRTConnect:
            ``n_candidates`` per start when the stage ends on an intersection).
        path_length: Length of this stage's interpolated path in the chosen plan.
        max_violation: Largest ground-truth ||h_i|| along it (NaN: no ground truth).
        max_model_violation: Largest ||h_i|| of the constraint it planned on (NaN: a free stage).
        n_points: Interpolated states in it.
    """

    name: str
    solved: bool
    time_s: float
    n_solves: int
    path_length: float = float("nan")
    max_violation: float = float("nan")
    max_model_violation: float = float("nan")
    n_points: int = 0

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and np.isnan(v) else v) for k, v in self.__dict__.items()}


@dataclass
class PlanResult:
    """A plan of the whole sequence.

    Attributes:
        solved: Every stage reached its goal.
        time_s: Total planning time [s].
        path_length: Length of the joined interpolated path.
        max_violation: Largest ground-truth constraint error along the path, each point measured
            on its own stage's manifold (NaN unless every constrained stage has a ground truth).
        stages: One entry per manifold.
        path: Configurations, shape (M, d).
        stage_index: Stage of each configuration, shape (M,).
        failed_stage: Name of the first stage that found no path, if any.
        n_collision_checks: Validity checks made, goal sampling included.
        hit_time_cap: A solve was cut by the time cap (then the plan may vary between runs).
        max_model_violation: Largest ||h|| of each stage's own planning constraint along its part.
        warnings: One line per start or goal that lies far from a learned constraint's training
            samples, where that constraint is an extrapolation (see :func:`extrapolation_warnings`).
    """

    solved: bool
    time_s: float
    path_length: float
    max_violation: float
    stages: list[StageResult]
    path: np.ndarray
    stage_index: np.ndarray
    failed_stage: str | None = None
    n_collision_checks: int = 0
    hit_time_cap: bool = False
    max_model_violation: float = float("nan")
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready form (what ``plan --json`` prints)."""
        finite = lambda v: None if v is None or not np.isfinite(v) else float(v)  # noqa: E731
        return {
            "solved": bool(self.solved),
            "time_s": float(self.time_s),
            "path_length": finite(self.path_length),
            "max_violation": finite(self.max_violation),
            "max_model_violation": finite(self.max_model_violation),
            "failed_stage": self.failed_stage,
            "n_collision_checks": int(self.n_collision_checks),
            "stages": [stage.to_dict() for stage in self.stages],
            "path": self.path.tolist(),
            "stage_index": self.stage_index.tolist(),
            "hit_time_cap": bool(self.hit_time_cap),
            "warnings": list(self.warnings),
        }


@dataclass
class _Candidate:
    """A partial plan ending at a transition point."""

    end: np.ndarray  # (d,)
    cost: float
    segments: list[np.ndarray]  # one interpolated path (M_i, d) per finished stage
    vertices: list[np.ndarray]  # the same stages' simplified paths before interpolation, (K_i, d) each


def _planning_constraints(
    problem: Problem, constraints: Sequence[ob.Constraint | None]
) -> list[BatchedConstraint | None]:
    """The stage constraints as the planner uses them: each ``ob.Constraint`` as a
    :class:`~learned_constraints.batched_constraint.BatchedConstraint` (a plain one wrapped), ``None``
    (free) kept.

    Raises:
        InvalidOption: Not one constraint per stage, or one that is neither an ``ob.Constraint`` nor ``None``.
    """
    if len(constraints) != problem.n_stages:
        raise InvalidOption(f"Give one constraint per stage ({problem.n_stages}), got {len(constraints)}.")
    return [
        None
        if constraint is None
        else as_batched_constraint(constraint, f"The constraint of stage '{name}'", free=True)
        for name, constraint in zip(problem.names_of_stages(), constraints)
    ]


def _check_inputs(problem: Problem, constraints: Sequence[BatchedConstraint | None], project_endpoints: bool) -> None:
    d = problem.ambient_dim
    names = problem.names_of_stages()
    for name, constraint in zip(names, constraints):
        if constraint is None:
            continue
        if int(constraint.getAmbientDimension()) != d:
            raise DimensionMismatch(
                f"The constraint of stage '{name}' has d={constraint.getAmbientDimension()}, but problem "
                f"'{problem.name}' has d={d}. Use a model trained on this problem's configurations."
            )
    for index in range(problem.n_stages - 1):
        if constraints[index + 1] is None and problem.stage_goal(index) is None:
            raise InvalidOption(
                f"Stage '{names[index]}' is followed by the free stage '{names[index + 1]}', so it has no manifold "
                "to end on: give it a goal configuration of its own."
            )
    last = problem.n_stages - 1
    endpoints = [("start", problem.start, 0)]
    endpoints += [(f"goal of stage '{names[i]}'", problem.stage_goal(i), i) for i in range(last)]
    endpoints = [(label, point, i) for label, point, i in endpoints if point is not None]
    endpoints.append(("goal", problem.goal, last))
    for label, point, index in endpoints:
        if np.any(point < problem.lower) or np.any(point > problem.upper):
            raise InvalidOption(f"The {label} {np.round(point, 4).tolist()} lies outside the problem's bounds.")
        manifold = problem.manifolds[index]
        error = 0.0 if manifold is None else float(manifold.error(point[None])[0])
        if error > problem.tolerance:
            raise InvalidOption(
                f"The {label} is off the manifold of stage '{names[index]}': ||h|| = {error:.3g} "
                f"> {problem.tolerance:g}. Project it onto the manifold first."
            )
        if not project_endpoints and constraints[index] is not None:
            _check_on_constraint(label, point, constraints[index], names[index])
        if not problem.validity[index]().is_valid(point):
            raise InvalidOption(f"The {label} is in collision or outside the joint limits.")


def _check_on_constraint(label: str, point: np.ndarray, constraint: ob.Constraint, stage: str) -> None:
    """Refuse an endpoint farther from its stage's constraint than that constraint's tolerance."""
    value = np.zeros(int(constraint.getCoDimension()))
    constraint.function(np.array(point, dtype=np.float64), value)
    distance, tolerance = float(np.linalg.norm(value)), float(constraint.getTolerance())
    if distance > tolerance:
        raise InvalidOption(
            f"The {label} is off the constraint of stage '{stage}': ||h|| = {distance:.3g} > its tolerance "
            f"{tolerance:g}. A learned constraint need not pass exactly through the {label}: project the {label} "
            f"onto it first (model.project), or let the planner do it (SMPOptions(project_endpoints=True), "
            "--project-endpoints)."
        )


def extrapolation_warnings(problem: Problem, constraints: Sequence[ob.Constraint | None]) -> list[str]:
    """A line for each start or goal (the task's, and each stage's own goal) that lies farther from the
    training samples of its stage's learned constraint than that constraint's extrapolation radius.

    The distance is measured in joint space to the nearest training sample; the radius is the
    widest gap inside the samples themselves (the longest edge of their minimum spanning tree,
    :attr:`~learned_constraints.data_coverage.DataCoverage.extrapolation_radius`), so that a point
    amid the demonstrations, between two recorded strokes, is not reported and one outside them by
    more than that gap is. Constraints without samples (analytic ones, models saved without them)
    report nothing.
    """
    names = problem.names_of_stages()
    last = problem.n_stages - 1
    endpoints = [("start", problem.start, 0), ("goal", problem.goal, last)]
    endpoints += [(f"goal of stage '{names[i]}'", problem.stage_goal(i), i) for i in range(last)]
    lines = []
    for label, point, index in endpoints:
        constraint = constraints[index]
        if point is None or constraint is None:
            continue
        measured = data_support(constraint).distance_to_data(point)
        if measured is not None and measured[0] > measured[1]:
            distance, radius = measured
            lines.append(
                f"The {label} lies {distance:.3g} from the nearest demonstration of stage '{names[index]}' "
                f"(joint space), beyond the widest gap inside the demonstrations ({radius:.3g}): the learned "
                "constraint is an extrapolation there. Record demonstrations that reach it, or move it towards them."
            )
    return lines


def _largest_violation(constraint: ob.Constraint, points: np.ndarray) -> float:
    """The largest ||h|| of ``constraint`` over ``points`` (M, d)."""
    value = np.zeros(int(constraint.getCoDimension()))
    largest = 0.0
    for point in points:
        constraint.function(np.ascontiguousarray(point), value)
        largest = max(largest, float(np.linalg.norm(value)))
    return largest


def _onto(constraint: ob.Constraint | None, x: np.ndarray) -> np.ndarray:
    """x moved onto ``constraint`` by its own projection (a learned manifold differs slightly from the truth)."""
    y = np.array(x, dtype=np.float64)
    if constraint is not None and not bool(constraint.isSatisfied(y)):
        constraint.project(y)
    return y


class _StopWhenConverged:
    """Termination that depends on iterations, not on the clock, so that a seed fixes the plan.

    Stops after ``max_iterations``, or once the cost improved by less than ``improvement``
    (relative) over the last ``patience`` iterations, or once ``checker`` has made ``max_checks``
    validity checks (if given); the time budget is only a safety cap (a plan cut by it may differ
    between runs).
    """

    def __init__(
        self,
        planner,
        max_iterations: int,
        patience: int,
        improvement: float,
        time_cap: float,
        checker=None,
        max_checks: int | None = None,
    ) -> None:
        self.planner = planner
        self.checker = checker
        self.max_checks = max_checks
        self.max_iterations = max_iterations
        self.patience = patience
        self.improvement = improvement
        self.deadline = time.perf_counter() + time_cap
        self.reference_cost = np.inf
        self.reference_iteration = 0
        self.optimizing = hasattr(planner, "bestCost")
        self.hit_time_cap = False

    def __call__(self) -> bool:
        if time.perf_counter() >= self.deadline:
            self.hit_time_cap = True
            return True
        if self.max_checks is not None and self.checker.n_checks >= self.max_checks:
            return True
        if not self.optimizing:
            return False
        iteration = self.planner.numIterations()
        if iteration >= self.max_iterations:
            return True
        cost = self.planner.bestCost().value()
        if not np.isfinite(cost):
            return False
        if cost < self.reference_cost * (1.0 - self.improvement):
            self.reference_cost = cost
            self.reference_iteration = iteration
            return False
        return iteration - self.reference_iteration >= self.patience


class SequentialManifoldPlanner:
    """Plans a :class:`~problems.problem.Problem` stage by stage with OMPL.

    Args:
        problem: The task.
        options: Planner settings; defaults to ``SMPOptions()``.
        constraints: The constraint to plan on per stage (``None``: free motion); defaults to the
            problem's ``stage_constraints()``. Any ``ob.Constraint`` will do: a learned one
            (``lc.LearnedConstraint``), an analytic manifold, or a plain one of your own with only
            ``function`` and ``jacobian``, whose batched methods are derived
            (:func:`~learned_constraints.batched_constraint.as_batched_constraint`).

    Raises:
        InvalidOption: A constraint that is not an ``ob.Constraint`` (or ``None``), a free stage after
            a stage without a goal of its own, an endpoint off its manifold, outside the bounds or invalid.
        DimensionMismatch: A constraint whose d differs from the problem's.
    """

    def __init__(
        self,
        problem: Problem,
        options: SMPOptions | None = None,
        constraints: Sequence[ob.Constraint | None] | None = None,
    ) -> None:
        self.problem = problem
        self.options = options or SMPOptions()
        self.constraints = _planning_constraints(
            problem, list(problem.stage_constraints() if constraints is None else constraints)
        )
        _check_inputs(problem, self.constraints, self.options.project_endpoints)
        self.warnings = extrapolation_warnings(problem, self.constraints)
        extent = float(np.max(problem.upper - problem.lower))
        self.planner_range = self.options.planner_range or 0.05 * extent
        self.rng = np.random.default_rng(self.options.seed)
        self.n_collision_checks = 0
        self.hit_time_cap = False

    # -- one solve -------------------------------------------------------------------------
    def _space(self, index: int):
        """The OMPL space information of stage ``index`` (its constraint's, or the box's)."""
        problem, constraint = self.problem, self.constraints[index]
        if constraint is None:
            return free_space(problem.lower, problem.upper, self.options.delta)[1]
        return projected_space(constraint, problem.lower, problem.upper, self.options.delta)[1]

    def _solve_stage(
        self, index: int, start: np.ndarray, pool: np.ndarray | None, budget: float, max_checks: int | None = None
    ) -> tuple[list[tuple[np.ndarray, np.ndarray, float]], int]:
        """Plan stage ``index`` from ``start``, giving up after ``max_checks`` validity checks if
        given; returns (vertices (K, d), interpolated path (M, d), length) per kept end, and the
        validity checks it made."""
        problem, options = self.problem, self.options
        own_goal = problem.stage_goal(index)
        if self._already_there(index, start):
            return [(start[None, :], start[None, :], 0.0)], 0
        if own_goal is None:
            step = self._step_onto_next(index, start)
            if step is not None:
                return [step], 0
        constraint = self.constraints[index]
        si = self._space(index)
        setup = og.SimpleSetup(si)
        checker = problem.validity[index](start)
        setup.setStateValidityChecker(checker)
        setup.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        setup.setStartState(state_from_array(si, start))
        if own_goal is not None:
            setup.setGoalState(state_from_array(si, _onto(constraint, own_goal)), options.goal_tolerance)
        else:
            following = self.constraints[index + 1]
            goal = IntersectionGoal(si, following, pool, threshold=1e-6, rng=self.rng)
            setup.setGoal(goal)
        planner = make_planner(options.planner, si, self.planner_range, options.goal_bias)
        setup.setPlanner(planner)
        setup.setup()
        stop = _StopWhenConverged(
            planner, options.max_iterations, options.patience, options.improvement, budget, checker, max_checks
        )
        status = setup.solve(ob.PlannerTerminationCondition(stop))
        self.hit_time_cap |= stop.hit_time_cap
        solved = status == ob.PlannerStatus.EXACT_SOLUTION
        results = self._kept_paths(si, setup, planner, checker, index) if solved else []
        # Counted after the paths are kept: simplifying and the final check of every point check too.
        self.n_collision_checks += checker.n_checks
        return results, checker.n_checks

    def _kept_paths(self, si, setup, planner, checker, index: int) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """The solved stage's paths to keep, simplified and interpolated: (vertices (K, d), points (M, d),
        length) each."""
        options, d = self.options, self.problem.ambient_dim
        if options.planner == "rrtconnect" or self.problem.stage_goal(index) is not None:
            ends = [setup.getSolutionPath()]
        else:
            ends = self._tree_paths(si, planner, self.constraints[index + 1], d)
        results = []
        simplifier = og.PathSimplifier(si)
        for path in ends:
            simplifier.simplify(path, options.simplify_time)
            vertices = path_to_array(path, d)
            path.interpolate()
            points = path_to_array(path, d)
            # The interpolated states lie between those the motion checks visited: keep a path only
            # if every one of its points is valid.
            if checker.are_valid(points).all():
                results.append((vertices, points, polyline_length(points)))
        return results

    def _already_there(self, index: int, start: np.ndarray) -> bool:
        """Whether stage ``index`` starts on its own goal (e.g. a grasp stage entered at the grasp)."""
        own_goal = self.problem.stage_goal(index)
        if own_goal is not None:
            target = _onto(self.constraints[index], own_goal)
            return bool(np.linalg.norm(start - target) <= self.options.goal_tolerance)
        following = self.constraints[index + 1]
        value = np.zeros(int(following.getCoDimension()))
        following.function(start, value)
        return bool(np.linalg.norm(value) <= 1e-6)

    def _step_onto_next(self, index: int, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
        """Stage ``index`` as one motion from ``start`` to its projection onto M_index ∩ M_index+1, if
        that lies within one planner range and the motion is valid; else None.

        A start near the intersection is common where the stages' constraints come from different
        sources: the previous stage ended on its own intersection with a learned manifold's analytic
        twin, a few thousandths off the learned one. The planner would then search for a path to a
        pool point, all of them far away, for a motion of a few thousandths.
        """
        problem = self.problem
        constraints = [c for c in self.constraints[index : index + 2] if c is not None]
        projected, converged = StackedConstraint(constraints).project_points(
            start[None], bounds=(problem.lower, problem.upper)
        )
        target = projected[0]
        if not converged[0] or not np.linalg.norm(target - start) <= self.planner_range:
            return None
        # The stage's free space from this start checks the target, the motion and its points.
        here, there = problem.validity[index](start), problem.validity[index + 1]()
        valid = near_every_data(constraints, target[None])[0] and here.is_valid(target) and there.is_valid(target)
        if valid:
            si = self._space(index)
            si.setStateValidityChecker(here)
            si.setup()
            valid = motion_checker(si, problem.ambient_dim)(start, target)
        if valid:
            path = array_to_path(si, np.array([start, target]))
            path.interpolate()
            points = path_to_array(path, problem.ambient_dim)
            valid = bool(here.are_valid(points).all())
        self.n_collision_checks += here.n_checks + there.n_checks
        return (np.array([start, target]), points, polyline_length(points)) if valid else None

    def _tree_paths(self, si, planner, following: ob.Constraint, d: int) -> list[og.PathGeometric]:
        """Paths from the root to the most promising transition points of an RRT* tree."""
        data = ob.PlannerData(si)
        planner.getPlannerData(data)
        n = data.numVertices()
        states = [data.getVertex(i).getState() for i in range(n)]
        X = np.array([state_to_array(s, d) for s in states])
        parent = np.full(n, -1)
        for i in range(n):
            for child in data.getEdges(i):
                parent[child] = i
        value = np.zeros(int(following.getCoDimension()))
        reached = []
        for i in range(n):
            following.function(X[i], value)
            if np.linalg.norm(value) <= 1e-6:
                reached.append(i)
        cost = np.full(n, np.nan)

        def cost_to_come(i: int) -> float:
            chain = []
            while i >= 0 and np.isnan(cost[i]):
                chain.append(i)
                i = parent[i]
            base = 0.0 if i < 0 else cost[i]
            for j in reversed(chain):
                p = parent[j]
                base = base + (0.0 if p < 0 else float(np.linalg.norm(X[j] - X[p])))
                cost[j] = base
            return cost[chain[0]] if chain else base

        scored = sorted(reached, key=lambda i: cost_to_come(i) + float(np.linalg.norm(X[i] - self.problem.goal)))
        chosen = self._diverse(scored, X, 2 * self.options.n_candidates)
        paths = []
        for i in chosen:
            chain = []
            while i >= 0:
                chain.append(i)
                i = parent[i]
            path = og.PathGeometric(si)
            for j in reversed(chain):
                path.append(states[j])
            paths.append(path)
        return paths

    def _diverse(self, order: Sequence[int], X: np.ndarray, limit: int) -> list[int]:
        kept: list[int] = []
        for i in order:
            if all(np.linalg.norm(X[i] - X[j]) >= self.options.candidate_separation for j in kept):
                kept.append(i)
            if len(kept) == limit:
                break
        return kept

    # -- the chain ---------------------------------------------------------------------------
    def _pool(self, index: int) -> np.ndarray:
        problem = self.problem
        here, there = problem.validity[index](), problem.validity[index + 1]()
        constraints = [c for c in self.constraints[index : index + 2] if c is not None]
        pool = sample_intersection(
            constraints,
            problem.lower,
            problem.upper,
            lambda x: here.is_valid(x) and there.is_valid(x),
            self.options.n_goal_samples,
            self.rng,
        )
        self.n_collision_checks += here.n_checks + there.n_checks
        return pool

    def plan(self) -> PlanResult:
        """Run SMP; a stage without a path gives ``solved=False`` and its name in ``failed_stage``."""
        problem, options = self.problem, self.options
        names = problem.names_of_stages()
        t_start = time.perf_counter()
        start = _onto(self.constraints[0], problem.start)
        frontier = [_Candidate(end=start, cost=0.0, segments=[], vertices=[])]
        stage_reports: list[StageResult] = []
        for index in range(problem.n_stages):
            t_stage = time.perf_counter()
            last = index == problem.n_stages - 1
            pool = None if problem.stage_goal(index) is not None else self._pool(index)
            children: list[_Candidate] = []
            # RRT* keeps several ends of one tree; RRTConnect returns one path a solve, so it is
            # solved once per transition point to keep.
            repeats = options.n_candidates if options.planner == "rrtconnect" and pool is not None else 1
            n_solves, fewest_checks = 0, None
            if pool is None or len(pool):
                for number, candidate in [(n, c) for n, c in enumerate(frontier) for _ in range(repeats)]:
                    # What is left of the time cap, shared by the solves still to come (unused time carries over).
                    solves_left = (len(frontier) - number) * repeats + options.n_candidates * repeats * (
                        problem.n_stages - 1 - index
                    )
                    budget = (options.time_limit - (time.perf_counter() - t_start)) / solves_left
                    n_solves += 1
                    # Once a solve of this stage succeeded, the others only compete with it for the
                    # shortest chain: one that needs many times its checks (a start in a cramped
                    # corner of the manifold) gives up rather than hold the plan up for seconds.
                    max_checks = None if fewest_checks is None else max(SIBLING_CHECKS, SIBLING_FACTOR * fewest_checks)
                    kept, checks = self._solve_stage(index, candidate.end, pool, budget, max_checks)
                    if kept:
                        fewest_checks = checks if fewest_checks is None else min(fewest_checks, checks)
                    for vertices, points, length in kept:
                        children.append(
                            _Candidate(
                                points[-1],
                                candidate.cost + length,
                                [*candidate.segments, points],
                                [*candidate.vertices, vertices],
                            )
                        )
            stage_reports.append(StageResult(names[index], bool(children), time.perf_counter() - t_stage, n_solves))
            if not children:
                return self._failure(stage_reports, names[index], time.perf_counter() - t_start)
            children.sort(key=lambda c: c.cost + (0.0 if last else float(np.linalg.norm(c.end - problem.goal))))
            ends = np.array([c.end for c in children])
            frontier = [children[i] for i in self._diverse(range(len(children)), ends, options.n_candidates)]
        best = frontier[0]
        if options.slide_transitions and problem.n_stages > 1:
            best = self._slid(best)
        for index, (a, b) in ((0, (problem.start, best.segments[0][0])), (-1, (best.segments[-1][-1], problem.goal))):
            if not problem.validity[index]().are_valid(self._straight(a, b)).all():
                # The step between a given endpoint and its projection onto a learned constraint collides.
                return self._failure(stage_reports, names[index], time.perf_counter() - t_start)
        return self._success(best, stage_reports, time.perf_counter() - t_start)

    def _slid(self, best: _Candidate) -> _Candidate:
        """``best`` with its transition points slid along their intersections (:mod:`planners.transitions`),
        if that gives a shorter chain whose every interpolated point is valid; else ``best``."""
        problem, options, d = self.problem, self.options, self.problem.ambient_dim
        stages, spaces = [], []
        for index, vertices in enumerate(best.vertices):
            si = self._space(index)
            checker = problem.validity[index](best.segments[index][0])
            si.setStateValidityChecker(checker)
            si.setup()
            spaces.append((si, checker))
            stages.append(StagePath(vertices, self.constraints[index], motion_checker(si, d), shortcutter(si, d)))
        transition_checkers = [(problem.validity[i](), problem.validity[i + 1]()) for i in range(problem.n_stages - 1)]
        paths = slide_transitions(
            stages,
            [problem.stage_goal(i) is None for i in range(problem.n_stages - 1)],
            problem.lower,
            problem.upper,
            lambda i, x: (
                near_every_data(self.constraints[i : i + 2], x[None])[0]
                and transition_checkers[i][0].is_valid(x)
                and transition_checkers[i][1].is_valid(x)
            ),
            initial_step=self.planner_range,
            resolution=options.delta,
        )
        self.n_collision_checks += sum(a.n_checks + b.n_checks for a, b in transition_checkers)
        self.n_collision_checks += sum(checker.n_checks for _, checker in spaces)
        segments, vertex_paths, cost = [], [], 0.0
        for index, ((si, _), vertices) in enumerate(zip(spaces, paths)):
            path = array_to_path(si, vertices)
            og.PathSimplifier(si).simplify(path, options.simplify_time)
            vertex_paths.append(path_to_array(path, d))
            path.interpolate()
            points = path_to_array(path, d)
            # A stage's free space may depend on where it starts (a grasp): check it from its new start.
            checker = problem.validity[index](points[0])
            valid = checker.are_valid(points).all()
            self.n_collision_checks += checker.n_checks
            if not valid:
                return best
            segments.append(points)
            cost += polyline_length(points)
        if not cost < best.cost:
            return best
        return _Candidate(segments[-1][-1], cost, segments, vertex_paths)

    def _straight(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Points from a to b (both (d,)) on the straight line, at most ``delta`` apart, ends included."""
        if not np.linalg.norm(b - a) > 0:
            return a[None]
        n_steps = int(np.ceil(np.linalg.norm(b - a) / self.options.delta))
        return a + np.linspace(0.0, 1.0, n_steps + 1)[:, None] * (b - a)

    def _failure(self, stages: list[StageResult], failed: str, elapsed: float) -> PlanResult:
        names = self.problem.names_of_stages()
        stages += [StageResult(name, False, 0.0, 0) for name in names[len(stages) :]]
        d = self.problem.ambient_dim
        return PlanResult(
            False,
            elapsed,
            float("nan"),
            float("nan"),
            stages,
            np.zeros((0, d)),
            np.zeros(0, dtype=int),
            failed,
            self.n_collision_checks,
            self.hit_time_cap,
            warnings=list(self.warnings),
        )

    def _success(self, best: _Candidate, stages: list[StageResult], elapsed: float) -> PlanResult:
        problem = self.problem
        segments = list(best.segments)
        for stage, constraint, points in zip(stages, self.constraints, segments):
            if constraint is not None:
                stage.max_model_violation = _largest_violation(constraint, points)
        # With project_endpoints, a learned first/last manifold may miss the task's start/goal: the
        # path starts (ends) with the straight step from (to) the given point, at the resolution delta.
        segments[0] = np.vstack([self._straight(problem.start, segments[0][0])[:-1], segments[0]])
        segments[-1] = np.vstack([segments[-1], self._straight(segments[-1][-1], problem.goal)[1:]])
        for stage, manifold, points in zip(stages, problem.manifolds, segments):
            stage.path_length = polyline_length(points)
            if manifold is not None:
                stage.max_violation = float(manifold.error(points).max())
            stage.n_points = len(points)
        constrained = [stage for stage, c in zip(stages, self.constraints) if c is not None]
        # Consecutive stages share their transition point: keep it once.
        path = np.vstack([segments[0], *[s[1:] for s in segments[1:]]])
        stage_index = np.concatenate(
            [np.full(len(segments[0]), 0), *[np.full(len(s) - 1, i) for i, s in enumerate(segments) if i]]
        )
        return PlanResult(
            solved=True,
            time_s=elapsed,
            path_length=polyline_length(path),
            # NaN (JSON null) unless every constrained stage has a ground truth.
            max_violation=float(np.max([stage.max_violation for stage in constrained], initial=0.0)),
            max_model_violation=float(np.max([stage.max_model_violation for stage in constrained], initial=0.0)),
            stages=stages,
            path=path,
            stage_index=stage_index,
            n_collision_checks=self.n_collision_checks,
            hit_time_cap=self.hit_time_cap,
            warnings=list(self.warnings),
        )


def plan(
    problem: Problem,
    options: SMPOptions | None = None,
    constraints: Sequence[ob.Constraint | None] | None = None,
) -> PlanResult:
    """Plan ``problem`` with SMP (see :class:`SequentialManifoldPlanner`).

    Seeds OMPL's random numbers with ``options.seed`` when this is the process's first use of them.
    """
    options = options or SMPOptions()
    ou.RNG.setSeed(int(options.seed))
    return SequentialManifoldPlanner(problem, options, constraints).plan()
