"""Goal pools: points on the intersection, drawn where a learned constraint was taught."""

import numpy as np
import pytest

import learned_constraints as lc
from planners.constraint_stack import StackedConstraint
from planners.goal_regions import sample_intersection

LOWER, UPPER = np.array([-1.5, -1.5, -0.2]), np.array([1.5, 1.5, 1.5])


@pytest.fixture(scope="module")
def cap(shared_model):
    """A learned constraint taught only the cap z > 0.3 of the unit sphere (the model: tests/conftest.py)."""
    return lc.LearnedConstraint(shared_model("cap_ecomann"))


def _usable_share(constraint, starts):
    """The share of starts whose bounded projection lands inside the box and near the data."""
    X, converged = StackedConstraint([constraint]).project_points(starts, bounds=(LOWER, UPPER))
    usable = converged & np.all((X > LOWER) & (X < UPPER), axis=1)
    return constraint.near_data(X[usable]).sum() / len(starts)


def test_starts_pulled_toward_the_data_land_near_it_more_often(cap):
    starts = np.random.default_rng(1).uniform(LOWER, UPPER, (400, 3))
    pulled = cap.toward_data(starts)
    assert pulled.shape == starts.shape
    assert _usable_share(cap, pulled) > 0.5 > _usable_share(cap, starts) + 0.1


def test_a_pool_lies_on_the_learned_constraint_near_its_data(cap):
    pool = sample_intersection([cap], LOWER, UPPER, lambda x: True, 50, np.random.default_rng(2))
    assert pool.shape == (50, 3)
    assert cap.near_data(pool).all()
    assert np.abs(cap.h(pool)).max() < 1e-6
    assert ((pool > LOWER) & (pool < UPPER)).all()
