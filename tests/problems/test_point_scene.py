"""The point robot's validity checker agrees with MuJoCo's own collision test on the same scene."""

from collections.abc import Sequence

import mujoco
import numpy as np
import ompl.base as ob
import pytest

from learned_constraints import DimensionMismatch
from problems.hourglass import LOWER, POINT_RADIUS, UPPER, hourglass_obstacles
from problems.point_scene import Box, PointSceneValidity
from problems.validity import MujocoValidityChecker


def point_scene_xml(obstacles: Sequence[Box], radius: float, lower: np.ndarray, upper: np.ndarray) -> str:
    """The reference: MuJoCo's version of the scene, a sphere of ``radius`` on slide joints x, y, z among boxes."""
    boxes = "\n".join(
        f'    <geom name="obstacle{i}" type="box" pos="{b.center[0]} {b.center[1]} {b.center[2]}" '
        f'size="{b.half_size[0]} {b.half_size[1]} {b.half_size[2]}" contype="2" conaffinity="1" rgba="0.8 0.3 0.3 1"/>'
        for i, b in enumerate(obstacles)
    )
    joints = "\n".join(
        f'      <joint name="{axis}" type="slide" axis="{v}" range="{lo} {hi}" limited="true"/>'
        for axis, v, lo, hi in zip("xyz", ("1 0 0", "0 1 0", "0 0 1"), lower, upper)
    )
    return f"""<mujoco model="point">
  <option gravity="0 0 0"/>
  <worldbody>
{boxes}
    <body name="point">
{joints}
      <geom name="point" type="sphere" size="{radius}" contype="1" conaffinity="2" rgba="0.2 0.4 0.9 1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def checkers():
    boxes = hourglass_obstacles()
    model = mujoco.MjModel.from_xml_string(point_scene_xml(boxes, POINT_RADIUS, LOWER, UPPER))
    return PointSceneValidity(boxes, POINT_RADIUS, LOWER, UPPER)(), MujocoValidityChecker(
        model, lower=LOWER, upper=UPPER
    )


def test_the_verdicts_equal_mujocos_on_random_points_and_near_the_boxes(checkers):
    ours, mujocos = checkers
    rng = np.random.default_rng(0)
    near = np.concatenate([np.asarray(b.center) + rng.uniform(-1.2, 1.2, (400, 3)) * (np.asarray(b.half_size) + 0.05)
                           for b in hourglass_obstacles()])  # fmt: skip
    Q = np.concatenate([rng.uniform(LOWER - 0.1, UPPER + 0.1, (4000, 3)), near])
    expected = mujocos.are_valid(Q)
    assert 0.05 < expected.mean() < 0.95  # both verdicts occur
    np.testing.assert_array_equal(ours.are_valid(Q), expected)
    np.testing.assert_array_equal([ours.is_valid(q) for q in Q], expected)


def test_ompl_states_nan_and_wrong_shapes(checkers):
    ours, _ = checkers
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    bounds.setLow(-5.0)
    bounds.setHigh(5.0)
    space.setBounds(bounds)
    state = ob.SpaceInformation(space).allocState()
    inside, blocked = np.array([0.0, 0.0, 3.5]), np.array([0.95, 0.95, 1.6])
    for point, expected in ((inside, True), (blocked, False)):
        state[0], state[1], state[2] = point
        assert ours(state) is expected and ours.is_valid(point) is expected
    assert not ours.is_valid(np.array([np.nan, 0.0, 0.0]))
    before = ours.n_checks
    ours.are_valid(np.stack([inside, blocked]))
    assert ours.n_checks == before + 2
    with pytest.raises(DimensionMismatch, match=r"shape \(3,\), got \(2,\)"):
        ours.is_valid(np.zeros(2))
