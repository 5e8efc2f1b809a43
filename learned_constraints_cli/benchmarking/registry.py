"""Named benchmark scenarios: which problem, how many runs, how long each, what to learn from.

A scenario is a small frozen record per problem. ``get_scenario(name)`` returns the registered
one, or, for a problem registered in ``problems`` without a scenario here, a default built from
the problem itself (its ``dataset`` and the defaults below).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from learned_constraints.exceptions import InvalidOption
from problems.registry import get_problem

DEFAULT_RUNS = 20
DEFAULT_TIME_LIMIT = 60.0  # [s]
DEFAULT_TRAINING_POINTS = 2000


@dataclass(frozen=True)
class Scenario:
    """One benchmark problem and how to benchmark it.

    Attributes:
        problem: Problem name (``problems.get_problem``).
        runs: Runs per constraint when ``--runs`` is not given.
        time_limit: Planning-time cap of one run when ``--time`` is not given [s].
        dataset: Dataset that samples the learnable stage (``None``: the problem's own).
        training_points: N, points generated for training a learned model.
        training_seed: Seed of the training data and of the model.
    """

    problem: str
    runs: int = DEFAULT_RUNS
    time_limit: float = DEFAULT_TIME_LIMIT
    dataset: str | None = None
    training_points: int = DEFAULT_TRAINING_POINTS
    training_seed: int = 0

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise InvalidOption(f"Scenario '{self.problem}': runs must be >= 1, got {self.runs}.")
        if not self.time_limit > 0:
            raise InvalidOption(f"Scenario '{self.problem}': time_limit must be > 0, got {self.time_limit}.")
        if self.training_points < 10:
            raise InvalidOption(
                f"Scenario '{self.problem}': training_points must be >= 10, got {self.training_points}."
            )


SCENARIOS: dict[str, Scenario] = {
    scenario.problem: scenario
    for scenario in (
        Scenario("hourglass"),
        Scenario("hourglass-obstacles"),
        Scenario("arm-plane", training_points=999),
        Scenario("cup-carry"),
        Scenario("handover", training_points=2002),
    )
}


def get_scenario(name: str) -> Scenario:
    """The scenario of problem ``name``.

    Raises:
        UnknownName: ``name`` is not a registered problem; the message lists them.
    """
    problem = get_problem(name)  # raises UnknownName for an unknown problem
    scenario = SCENARIOS.get(name, Scenario(name))
    if scenario.dataset is None:
        return replace(scenario, dataset=problem.dataset)
    return scenario
