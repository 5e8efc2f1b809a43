"""Settings of the sequential manifold planner, apart from the algorithm."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

from learned_constraints.exceptions import InvalidOption, unknown_name_error

from .ompl_setup import PLANNERS


@dataclass(frozen=True)
class SMPOptions:
    """How SMP plans each stage.

    Attributes:
        planner: OMPL planner per stage: ``rrtconnect`` (default; fast, its first path, solved
            ``n_candidates`` times per kept start), ``rrtstar`` or ``informedrrtstar``
            (asymptotically optimal; several ends of one tree are kept).
        time_limit: Safety cap on the planning time of the whole sequence [s], shared by the
            stage solves (each may use what is left divided by the solves still to come).
            Solves normally stop earlier, by iteration counts, which keeps plans reproducible
            by seed; a solve cut by this cap may differ between runs.
        n_candidates: Transition points kept per stage; each is the start of one solve of the
            next stage, and the cheapest chain wins.
        candidate_separation: Kept transition points are at least this far apart [configuration units].
        max_iterations: RRT* iterations per stage solve at most (RRTConnect stops at its first path).
        patience: A stage solve stops early when its cost improved by less than
            ``improvement`` (relative) during the last ``patience`` iterations.
        improvement: See ``patience``.
        planner_range: Longest tree edge; ``None`` takes 5 % of the largest bound extent.
        delta: Step of the discrete geodesic, also the collision-checking resolution along motions.
        goal_bias: Probability that RRT* grows towards a sampled transition point.
        n_goal_samples: Points sampled on each intersection M_i ∩ M_{i+1} as goal states.
        simplify_time: Time for OMPL's path simplifier per kept stage path [s].
        goal_tolerance: Distance at which the final goal counts as reached.
        project_endpoints: A start (goal) off the first (last) stage's constraint by more than that
            constraint's tolerance, as a learned manifold may be, is refused with the distance
            (``False``), or projected onto it, the plan then starting (ending) with the step from
            the given point (``True``).
        slide_transitions: Once the chain is planned, move each transition point along its
            intersection to shorten the chain (:mod:`planners.transitions`); ``False`` keeps the
            points the stage solves reached.
        seed: Seed of OMPL's and this planner's random numbers.
    """

    planner: str = "rrtconnect"
    time_limit: float = 60.0
    n_candidates: int = 3
    candidate_separation: float = 0.25
    max_iterations: int = 2000
    patience: int = 300
    improvement: float = 0.01
    planner_range: float | None = None
    delta: float = 0.05
    goal_bias: float = 0.2
    n_goal_samples: int = 256
    simplify_time: float = 0.2
    goal_tolerance: float = 1e-6
    project_endpoints: bool = False
    slide_transitions: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise unknown_name_error("planner", self.planner, PLANNERS)
        for name in ("n_candidates", "max_iterations", "patience", "n_goal_samples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise InvalidOption(f"{name} must be an integer, got {value!r}.")
        for name in (
            "time_limit",
            "candidate_separation",
            "improvement",
            "delta",
            "goal_bias",
            "simplify_time",
            "goal_tolerance",
            "planner_range",
        ):
            value = getattr(self, name)
            if not (isinstance(value, numbers.Real) or (value is None and name == "planner_range")):
                raise InvalidOption(f"{name} must be a number, got {value!r}.")
        positive = {
            "time_limit": self.time_limit,
            "delta": self.delta,
            "simplify_time": self.simplify_time,
            "goal_tolerance": self.goal_tolerance,
        }
        for name, value in positive.items():
            if not value > 0:
                raise InvalidOption(f"{name} must be > 0, got {value}.")
        if self.planner_range is not None and not self.planner_range > 0:
            raise InvalidOption(f"planner_range must be > 0 or None, got {self.planner_range}.")
        if self.max_iterations < 1 or self.patience < 1:
            raise InvalidOption("max_iterations and patience must be >= 1.")
        if self.n_candidates < 1:
            raise InvalidOption(f"n_candidates must be >= 1, got {self.n_candidates}.")
        if self.n_goal_samples < 1:
            raise InvalidOption(f"n_goal_samples must be >= 1, got {self.n_goal_samples}.")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise InvalidOption(f"goal_bias must be in [0, 1], got {self.goal_bias}.")
        if self.candidate_separation < 0 or self.improvement < 0:
            raise InvalidOption("candidate_separation and improvement must be >= 0.")
        for name in ("project_endpoints", "slide_transitions"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidOption(f"{name} must be True or False, got {getattr(self, name)!r}.")
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or not 0 <= self.seed < 2**64:
            raise InvalidOption(f"seed must be an integer in [0, 2**64), got {self.seed!r}.")
