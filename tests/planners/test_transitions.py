"""Sliding transition points along intersections, on planes where the shortest chain is known."""

import numpy as np
import pytest

from planners.transitions import StagePath, estimated_length, slide_transitions
from problems import Plane, Sphere

LOWER, UPPER = np.full(3, -3.0), np.full(3, 3.0)


def _chain(check_motion=lambda a, b: True):
    # Stage 0 on the floor z = 0 from the origin, stage 1 on the wall x = 1 up to (1, 2, 1); they meet
    # on the line x = 1, z = 0. Unfolded, the shortest chain is straight: it crosses at (1, 1, 0).
    floor, wall = Plane((0.0, 0.0, 1.0), 0.0), Plane((1.0, 0.0, 0.0), 1.0)
    transition = np.array([1.0, -1.0, 0.0])
    return [
        StagePath(np.array([[0.0, 0.0, 0.0], transition]), floor, check_motion, lambda v: v),
        StagePath(np.array([transition, [1.0, 2.0, 1.0]]), wall, check_motion, lambda v: v),
    ]


def _slide(stages, movable=(True,)):
    return slide_transitions(stages, list(movable), LOWER, UPPER, lambda i, x: True, initial_step=0.4, resolution=0.05)


def test_the_transition_slides_to_where_the_unfolded_chain_is_straight():
    paths = _slide(_chain())
    np.testing.assert_allclose(paths[0][-1], [1.0, 1.0, 0.0], atol=2e-2)
    np.testing.assert_array_equal(paths[0][-1], paths[1][0])
    np.testing.assert_array_equal(paths[0][0], [0.0, 0.0, 0.0])  # the ends stay
    np.testing.assert_array_equal(paths[1][-1], [1.0, 2.0, 1.0])
    length = sum(np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in paths)
    assert length == pytest.approx(np.sqrt(8.0), abs=1e-3)


def test_a_transition_does_not_slide_through_an_invalid_motion():
    # The motion up the wall is blocked from transitions at y > 0.2: the point stops at that border.
    paths = _slide(_chain(check_motion=lambda a, b: min(a[1], b[1]) <= 0.2))
    assert paths[0][-1][1] <= 0.2
    assert paths[0][-1][1] > 0.1


def test_a_transition_that_may_not_move_stays():
    stages = _chain()
    paths = _slide(stages, movable=(False,))
    np.testing.assert_array_equal(paths[0][-1], stages[0].vertices[-1])


def test_estimated_length_follows_the_manifold():
    # A quarter of a great circle, not its chord.
    length = estimated_length(Sphere(), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), 0.01)
    assert length == pytest.approx(np.pi / 2, rel=1e-3)
