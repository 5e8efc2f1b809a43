"""The robot planning problems: well-formed, endpoints valid, the learnable stage is the dataset's
manifold, and the MuJoCo picture of a path is written."""

import numpy as np
import pytest

from problems.datasets import generate_dataset, ground_truth_for
from problems.registry import get_problem, problem_names
from problems.rendering import render_path
from problems.robots import load_model

ROBOT_PROBLEMS = ("arm-plane", "cup-carry", "handover")


@pytest.fixture(scope="module", params=ROBOT_PROBLEMS)
def problem(request):
    return get_problem(request.param)


def test_registered():
    assert set(ROBOT_PROBLEMS) <= set(problem_names())


def test_endpoints_lie_on_their_manifolds_and_are_free(problem):
    assert problem.manifolds[0].error(problem.start[None])[0] < 1e-9
    assert problem.manifolds[-1].error(problem.goal[None])[0] < 1e-9
    assert problem.validity[0]().is_valid(problem.start)
    assert problem.validity[-1]().is_valid(problem.goal)
    assert len(problem.names_of_stages()) == problem.n_stages


def test_learnable_stage_is_the_dataset_manifold(problem):
    q, meta = generate_dataset(problem.dataset, n=200, seed=0, progress=False)
    assert meta["ambient_dim"] == problem.ambient_dim
    stage = problem.manifolds[problem.learnable]
    assert stage.codim == meta["codim"]
    # The dataset's points are on the stage's manifold, and the dataset's ground truth agrees with it.
    assert stage.error(q).max() < 1e-6
    rng = np.random.default_rng(0)
    X = rng.uniform(problem.lower, problem.upper, size=(50, problem.ambient_dim))
    np.testing.assert_allclose(ground_truth_for(meta).error(X), stage.error(X), atol=1e-9)


def test_the_free_space_changes_between_stages():
    """cup-carry: the carried cup blocks a pose that the empty hand can take."""
    problem = get_problem("cup-carry")
    reach, carry = problem.validity[0](), problem.validity[2]()
    rng = np.random.default_rng(2)
    Q = rng.uniform(problem.lower, problem.upper, size=(2000, problem.ambient_dim))
    assert np.any(reach.are_valid(Q) != carry.are_valid(Q))


def test_render_path_writes_a_png(tmp_path):
    model = load_model("arm3", "arm_plane")
    path = np.linspace([-1.0, 0.8, 1.3], [1.0, 0.8, 1.3], 12)
    out = tmp_path / "path.png"
    render_path([model], path, out, width=160, height=120, n_ghosts=3)
    import matplotlib.image

    image = matplotlib.image.imread(out)
    assert image.shape[:2] == (120, 160) and image.std() > 0.01


def test_render_path_rejects_bad_input(tmp_path):
    from learned_constraints.exceptions import InvalidOption

    model = load_model("arm3", "arm_plane")
    with pytest.raises(InvalidOption, match="shape \\(M, d\\) with M >= 1"):
        render_path([model], np.zeros((0, 3)), tmp_path / "x.png")
    with pytest.raises(InvalidOption, match="stage_index must give"):
        render_path([model], np.zeros((2, 3)), tmp_path / "x.png", stage_index=[0, 1])
    with pytest.raises(InvalidOption, match="does not exist"):
        render_path([model], np.zeros((2, 3)), tmp_path / "missing" / "x.png")
