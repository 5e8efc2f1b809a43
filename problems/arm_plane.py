"""The arm-plane problem: a 3-DOF arm keeps its end effector on the plane z = 0.3 m around a column.

The arm (``arm3``: base yaw, two pitch joints) starts with its end effector at 0.8 m from the base,
60 degrees to the right of a tall column that stands 0.55 m in front of it, and must bring it to the
mirror position on the left. The column is too tall to reach over and the yaw joint cannot turn
through the back (its range is [-pi, pi]), so the end effector has to be pulled in towards the base,
where the whole arm fits between the column and the base, swung past, and pushed out again, staying
on the plane all the way: a single stage on the Plane dataset's manifold.
"""

from __future__ import annotations

import numpy as np

from .problem import Problem
from .rendering import robot_plot
from .robot_manifolds import EndEffectorOnPlane, inverse_kinematics
from .robots import Kinematics, joint_limits, load_model
from .validity import MujocoValidityChecker

PLANE_HEIGHT = 0.3  # [m], the Plane dataset's plane
REACH = 0.8  # [m], horizontal distance of start and goal from the base
SIDE_ANGLE = 1.0  # [rad], yaw of the goal (the start is at -SIDE_ANGLE)


def arm_plane() -> Problem:
    """The 3-DOF arm on the plane z = 0.3 around the column."""
    model = load_model("arm3", "arm_plane")
    kinematics = Kinematics(model)
    lower, upper = joint_limits(model, 3)
    endpoints = [
        inverse_kinematics(
            kinematics,
            [yaw, 0.8, 1.5],  # elbow up
            [REACH * np.cos(yaw), REACH * np.sin(yaw), PLANE_HEIGHT],
        )
        for yaw in (-SIDE_ANGLE, SIDE_ANGLE)
    ]

    def validity(start: np.ndarray | None = None) -> MujocoValidityChecker:
        return MujocoValidityChecker(model, lower=lower, upper=upper)

    return Problem(
        name="arm-plane",
        lower=lower,
        upper=upper,
        manifolds=(EndEffectorOnPlane(kinematics, (0.0, 0.0, 1.0), PLANE_HEIGHT),),
        start=endpoints[0],
        goal=endpoints[1],
        validity=(validity,),
        learnable=0,
        dataset="plane",
        description="3-DOF arm, end effector on the plane z = 0.3 m, around a tall column",
        stage_names=("end effector on the plane",),
        plot=robot_plot(("arm3", "arm_plane"), (model,)),
    )
