"""The problem registry: built-ins by name, problems of one's own, unknown names listed."""

import numpy as np
import pytest

from learned_constraints.exceptions import InvalidOption, UnknownName
from problems import Problem, Sphere, get_problem, problem_names, register_problem
from problems.registry import BUILTIN_PROBLEMS


@pytest.mark.parametrize("name", sorted(BUILTIN_PROBLEMS))
def test_every_builtin_problem_builds_under_its_name(name):
    problem = get_problem(name)
    assert isinstance(problem, Problem) and problem.name == name


def test_a_problem_of_ones_own_is_listed_and_built():
    @register_problem("test-one-sphere")
    def one_sphere() -> Problem:
        sphere = Sphere((0.0, 0.0, 0.0), 1.0)
        hourglass = get_problem("hourglass")
        return Problem(
            name="test-one-sphere",
            lower=hourglass.lower,
            upper=hourglass.upper,
            manifolds=(sphere,),
            start=np.array([1.0, 0.0, 0.0]),
            goal=np.array([0.0, 1.0, 0.0]),
            validity=hourglass.validity[1:2],
            learnable=0,
            dataset="sphere",
        )

    assert "test-one-sphere" in problem_names()
    assert get_problem("test-one-sphere").name == "test-one-sphere"


def test_a_builtin_name_cannot_be_taken():
    with pytest.raises(InvalidOption, match="'hourglass' is a built-in problem"):
        register_problem("hourglass")


def test_an_unknown_name_lists_the_available_ones():
    with pytest.raises(UnknownName, match="cup-carry.*hourglass"):
        get_problem("hourglas")
