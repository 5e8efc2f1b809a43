"""Sequential manifold planning on the hourglass, with real OMPL and MuJoCo."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from learned_constraints import DimensionMismatch, InvalidOption
from planners import SMPOptions, StackedConstraint, plan
from planners.smp import SIBLING_CHECKS, SIBLING_FACTOR, SequentialManifoldPlanner, _onto
from problems import Plane, Problem, Sphere, UnitCircle3D, get_problem
from problems.ompl_sphere_demo import SphereConstraint
from problems.point_scene import PointSceneValidity, PointValidityChecker


@pytest.fixture(scope="module")
def hourglass_plan():
    problem = get_problem("hourglass")
    return problem, plan(problem, SMPOptions(seed=3))


def test_hourglass_plan_stays_on_the_manifolds(hourglass_plan):
    problem, result = hourglass_plan
    assert result.solved and result.failed_stage is None
    errors = np.min([m.error(result.path) for m in problem.manifolds], axis=0)
    assert errors.max() < 1e-3
    # Each point also lies on its own stage's manifold.
    for index, manifold in enumerate(problem.manifolds):
        assert manifold.error(result.path[result.stage_index == index]).max() < 1e-3
    assert result.max_violation < 1e-3


def test_hourglass_plan_is_dense_and_joins_start_to_goal(hourglass_plan):
    problem, result = hourglass_plan
    steps = np.linalg.norm(np.diff(result.path, axis=0), axis=1)
    assert steps.max() <= 0.25
    np.testing.assert_allclose(result.path[0], problem.start, atol=1e-12)
    np.testing.assert_allclose(result.path[-1], problem.goal, atol=1e-9)
    assert [s.solved for s in result.stages] == [True, True, True]
    assert list(np.unique(result.stage_index)) == [0, 1, 2]


def test_hourglass_path_is_near_the_shortest(hourglass_plan):
    _, result = hourglass_plan
    # The shortest path on the surfaces is 7.516 long; CBiRRT's median is 7.69.
    assert 7.5 < result.path_length < 7.53
    assert result.path_length == pytest.approx(sum(s.path_length for s in result.stages), rel=1e-9)


def test_hourglass_transitions_slide_to_the_shortest_chains_azimuths(hourglass_plan):
    # The shortest chain switches manifolds at azimuths of about 96 and 174 degrees, or at their
    # mirror images about the start's azimuth of 45 degrees (-6 and -84).
    problem, result = hourglass_plan
    junctions = [result.path[result.stage_index == i][-1] for i in range(problem.n_stages - 1)]
    azimuths = np.degrees([np.arctan2(x[1], x[0]) for x in junctions])
    assert min(np.abs(azimuths - [96.0, 174.0]).max(), np.abs(azimuths - [-6.0, -84.0]).max()) < 3.0


def test_without_sliding_the_chain_keeps_the_transitions_the_solves_reached():
    problem = get_problem("hourglass")
    result = plan(problem, SMPOptions(seed=3, slide_transitions=False))
    assert result.solved
    assert result.path_length > 7.53  # RRTConnect's random transition points are rarely the best


def test_transition_points_lie_on_both_manifolds(hourglass_plan):
    problem, result = hourglass_plan
    for index in range(problem.n_stages - 1):
        junction = result.path[result.stage_index == index][-1][None]
        assert problem.manifolds[index].error(junction)[0] < 1e-4
        assert problem.manifolds[index + 1].error(junction)[0] < 1e-6


def test_obstacles_are_avoided():
    problem = get_problem("hourglass-obstacles")
    result = plan(problem, SMPOptions(seed=1))
    assert result.solved
    checker = problem.validity[0]()
    assert checker.are_valid(result.path).all()
    for box in problem.validity[0].obstacles:
        assert not box.contains(result.path, margin=problem.validity[0].radius).any()


def test_unreachable_next_manifold_reports_the_failed_stage():
    base = get_problem("hourglass")
    # The sphere never meets the plane z = 3, so the sphere stage cannot end.
    problem = replace(
        base,
        name="disjoint",
        manifolds=(base.manifolds[0], Sphere(), Plane((0.0, 0.0, 1.0), 3.0)),
        goal=np.array([0.5, 0.5, 3.0]),
    )
    result = plan(problem, SMPOptions(seed=0, max_iterations=200))
    assert not result.solved
    assert result.failed_stage == "sphere"
    assert result.to_dict()["path"] == []


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(start=np.array([1.5, 1.5, 2.0])), "start is off the manifold of stage"),
        (dict(start=np.array([2.5, 1.5, 2.75 + 3.125 - 1.125])), "outside the problem's bounds"),
        (dict(goal=np.array([0.0, 0.0, 0.0])), "goal is off the manifold of stage"),
    ],
)
def test_bad_problems_raise(change, match):
    problem = replace(get_problem("hourglass"), **change)
    with pytest.raises(InvalidOption, match=match):
        plan(problem, SMPOptions(seed=0))


def test_constraint_of_wrong_dimension_raises():
    problem = get_problem("hourglass")
    constraints = list(problem.manifolds)
    constraints[1] = Sphere((0.0, 0.0, 0.0, 0.0), 1.0)
    with pytest.raises(DimensionMismatch, match="has d=4, but problem 'hourglass' has d=3"):
        plan(problem, SMPOptions(seed=0), constraints)


@pytest.mark.parametrize(
    "options, match",
    [
        (dict(time_limit=0.0), "time_limit must be > 0"),
        (dict(planner="prm"), "Unknown planner 'prm'"),
        (dict(n_candidates=0), "n_candidates must be >= 1"),
        (dict(goal_bias=1.5), "goal_bias must be in"),
        (dict(slide_transitions=1), "slide_transitions must be True or False"),
    ],
)
def test_bad_options_raise(options, match):
    with pytest.raises(Exception, match=match):
        SMPOptions(**options)


@pytest.mark.parametrize("planner", ["rrtconnect", "rrtstar"])
def test_same_seed_gives_the_same_plan(planner):
    # OMPL seeds once per process, so each plan runs in a fresh interpreter.
    command = [sys.executable, "-m", "learned_constraints", "plan", "hourglass", "--seed", "7", "--json"]
    command += ["--planner", planner]
    first, second = (
        json.loads(subprocess.run(command, capture_output=True, text=True, check=True).stdout) for _ in range(2)
    )
    assert first["path"] == second["path"]
    assert first["path_length"] == second["path_length"]


def test_a_start_off_the_first_stages_constraint_is_refused_or_projected_when_asked():
    from problems import Paraboloid

    problem = get_problem("hourglass")
    shifted = Paraboloid(0.5, 0.5 + 0.01)  # like a learned manifold that misses the start by 0.01
    constraints = [shifted, *problem.manifolds[1:]]
    fast = SMPOptions(seed=1, planner="rrtconnect")
    expected = (
        r"The start is off the constraint of stage 'upper paraboloid': \|\|h\|\| = 0\.01 > its tolerance 0\.0001\. "
        r".*project_endpoints=True"
    )
    with pytest.raises(InvalidOption, match=expected):
        plan(problem, fast, constraints)
    result = plan(problem, replace(fast, project_endpoints=True), constraints)
    assert result.solved
    np.testing.assert_allclose(result.path[0], problem.start, atol=1e-12)  # the step from the given start
    assert shifted.error(result.path[1:2])[0] < 1e-4


def test_project_endpoints_must_be_a_bool():
    with pytest.raises(InvalidOption, match="project_endpoints must be True or False"):
        SMPOptions(project_endpoints="yes")


class _BlindToObstacles(PointValidityChecker):
    """OMPL's callback sees no boxes; ``are_valid`` (what SMP checks its final points with) does."""

    def __call__(self, state) -> bool:
        return True


def test_no_returned_point_is_one_its_stage_checker_rejects():
    problem = get_problem("hourglass-obstacles")
    blind = problem.validity[1]
    checker = _BlindToObstacles(blind.obstacles, blind.radius, blind.lower, blind.upper)
    validity = (problem.validity[0], lambda start=None: checker, problem.validity[2])
    result = plan(replace(problem, validity=validity), SMPOptions(seed=1))
    # The sphere stage's paths were planned through the band of boxes; SMP must drop every one
    # whose points the stage's checker rejects, and fail rather than return them.
    sphere_points = result.path[result.stage_index == 1]
    assert not result.solved or checker.are_valid(sphere_points).all()
    assert result.solved or result.failed_stage == problem.names_of_stages()[1]


class _SphereTaughtOnABand(Sphere):
    """The unit sphere as a learned constraint would see it (a ``DataSupport``): 'near its data' only
    on a band of azimuths that holds neither of the shortest chain's pairs of junctions (see above)."""

    BAND = (120.0, 160.0)  # degrees

    def set_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        pass

    def near_data(self, X: np.ndarray) -> np.ndarray:  # points (N, d) -> (N,), as LearnedConstraint.near_data
        azimuth = np.degrees(np.arctan2(X[:, 1], X[:, 0]))
        return (self.BAND[0] <= azimuth) & (azimuth <= self.BAND[1])

    def toward_data(self, X: np.ndarray) -> np.ndarray:
        return X

    def distance_to_data(self, x: np.ndarray) -> None:
        return None


def test_transitions_are_drawn_and_slid_only_near_a_learned_constraints_data():
    problem = get_problem("hourglass")
    sphere = _SphereTaughtOnABand((0.0, 0.0, 0.0), 1.0)
    result = plan(problem, SMPOptions(seed=3), [problem.manifolds[0], sphere, problem.manifolds[2]])
    assert result.solved
    junctions = np.array([result.path[result.stage_index == i][-1] for i in range(problem.n_stages - 1)])
    assert sphere.near_data(junctions).all(), np.degrees(np.arctan2(junctions[:, 1], junctions[:, 0]))


@pytest.fixture(scope="module")
def plain_sphere_plan():
    """The hourglass with its sphere stage given as OMPL's demo writes the sphere: an ``ob.Constraint``
    with only ``function`` and ``jacobian``, no batched methods."""
    base = get_problem("hourglass")
    problem = replace(base, constraints=(base.manifolds[0], SphereConstraint(), base.manifolds[2]))
    return problem, plan(problem, SMPOptions(seed=3))


def test_a_plain_ompl_constraint_plans_as_a_stage(plain_sphere_plan):
    problem, result = plain_sphere_plan
    assert result.solved and [stage.solved for stage in result.stages] == [True, True, True]
    on_sphere = result.path[result.stage_index == 1]
    assert len(on_sphere) > 10
    # OMPL's Newton projects onto the plain constraint to its tolerance (OMPL's default, 1e-4).
    assert np.abs(np.linalg.norm(on_sphere, axis=1) - 1.0).max() <= SphereConstraint().getTolerance()
    for index, manifold in enumerate(problem.manifolds):
        assert manifold.error(result.path[result.stage_index == index]).max() < 1e-3
    # Both transition points were drawn from stacks of the plain sphere and a paraboloid.
    for index in range(problem.n_stages - 1):
        junction = result.path[result.stage_index == index][-1][None]
        assert problem.manifolds[index].error(junction)[0] < 1e-4
        assert problem.manifolds[index + 1].error(junction)[0] < 1e-4
    assert result.path_length < 7.6  # and slid along them, as with the analytic sphere


def test_a_stack_with_a_plain_member_plans_as_a_stage():
    lower, upper = np.full(3, -2.0), np.full(3, 2.0)
    validity = PointSceneValidity([], 0.02, lower, upper)
    equator = StackedConstraint([SphereConstraint(), Plane((0.0, 0.0, 1.0), 0.0)])
    problem = Problem(
        name="onto-the-equator",
        lower=lower,
        upper=upper,
        manifolds=(None, UnitCircle3D()),
        start=np.array([0.0, 0.0, -1.5]),
        goal=np.array([-1.0, 0.0, 0.0]),
        validity=(validity, validity),
        constraints=(None, equator),
        stage_goals=(np.array([1.0, 0.0, 0.0]), None),
    )
    result = plan(problem, SMPOptions(seed=1))
    assert result.solved
    on_circle = result.path[result.stage_index == 1]
    assert UnitCircle3D().error(on_circle).max() < 1e-4
    # Free to (1, 0, 0), then half of the unit circle.
    assert result.path_length == pytest.approx(np.hypot(1.0, 1.5) + np.pi, rel=0.02)


@pytest.mark.parametrize(
    "stage_constraint, match",
    [
        (
            "sphere",
            r"stage 'sphere' is 'sphere', not an ompl\.base\.Constraint \(or None: free\)\. A constraint of "
            r"your own subclasses ob\.Constraint",
        ),
        (np.linalg.norm, r"not an ompl\.base\.Constraint \(or None: free\)"),
    ],
    ids=["string", "function"],
)
def test_what_is_no_constraint_is_refused_by_the_problem_and_the_planner(stage_constraint, match):
    base = get_problem("hourglass")
    constraints = (base.manifolds[0], stage_constraint, base.manifolds[2])
    with pytest.raises(InvalidOption, match=match):
        replace(base, constraints=constraints)
    with pytest.raises(InvalidOption, match=match):
        plan(base, SMPOptions(seed=0), constraints)


def test_a_further_solve_of_a_stage_gives_up_after_its_share_of_validity_checks():
    """The cap a plan sets on a stage's solves once one of them succeeded counts validity checks,
    not seconds, so the same seed still gives the same plan on a busy machine."""
    problem = get_problem("hourglass-obstacles")
    planner = SequentialManifoldPlanner(problem, SMPOptions(seed=3))
    start, pool = _onto(planner.constraints[0], problem.start), planner._pool(0)
    kept, checks = planner._solve_stage(0, start, pool, budget=30.0)
    assert kept and checks > 2 * SIBLING_CHECKS // SIBLING_FACTOR
    capped, capped_checks = planner._solve_stage(0, start, pool, budget=30.0, max_checks=2)
    assert not capped and 2 <= capped_checks < checks // 10


def test_a_robot_task_with_a_stage_that_starts_at_its_goal_plans():
    """cup-carry: its grasp stage starts on its goal, its place stage is one step onto the next
    manifold; neither is solved by OMPL, and the chain around them is planned on MuJoCo's robot."""
    problem = get_problem("cup-carry")
    result = plan(problem, SMPOptions(seed=0))
    assert result.solved, result.failed_stage
    lengths = {stage.name: stage.path_length for stage in result.stages}
    assert lengths["grasp"] == 0.0 and 0.0 < lengths["place"] < 0.05
    assert result.max_violation < 1e-3
