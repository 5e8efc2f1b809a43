"""The handover problem: the fixed 6-DOF arm hands an object to the mobile robot (d = 8).

Scene ``handover/handover.xml``: the ``arm6`` arm at the origin (q[0:6]) and a mobile robot on two
slide joints (q[6:8] = base x, y) with a tray; a post stands between the mobile robot's dock and its
exit. The object (a cylinder like the cup) is held upright in the hand.

Stages (SMP plans stage i on manifolds[i] until it reaches manifolds[i+1]):

0. ``reach`` on ``base parked at the dock`` (q[6:8] = DOCK): the arm brings the object to the
   waiting mobile robot until it also satisfies the handover constraint. The object moves with the hand.
1. ``handover`` on :class:`~problems.robot_manifolds.Handover` (the Handover dataset's manifold, the
   learnable stage): the hand keeps the object upright exactly at the tray's site while the mobile
   robot drives from the dock around the post to the exit; the arm follows. Both hold the object.
2. ``retreat`` on ``base parked at the exit`` (q[6:8] = EXIT): the object now rests on the tray
   (it moves with the mobile robot), the arm returns to its start pose.
"""

from __future__ import annotations

import numpy as np

from .analytic import AffineSubspace
from .attached_objects import ObjectShape, scene_with_object
from .problem import Problem
from .rendering import robot_plot
from .robot_manifolds import Handover, inverse_kinematics
from .robots import Kinematics, joint_limits, load_model, load_spec, site_id
from .validity import MujocoValidityChecker

OBJECT = ObjectShape("object", "cylinder", (0.035, 0.05), rgba=(0.2, 0.3, 0.9, 1.0))
DOCK = np.array([0.7, 0.45])  # [m], base x, y where the mobile robot waits
EXIT = np.array([0.7, -0.45])  # [m], where it ends, past the post
START_HAND = np.array([0.35, 0.0, 0.8])  # [m], the hand (holding the object upright) at the start and the end
# The task's box: arm joints as in cup-carry (elbow on one side), the base anywhere in its range.
TASK_LOWER = np.array([-1.6, -1.2, 0.0, -1.6, -2.2, -1.6, -np.inf, -np.inf])
TASK_UPPER = np.array([1.6, 1.5, 2.6, 1.6, 2.2, 1.6, np.inf, np.inf])


def _parked(position: np.ndarray, name: str) -> AffineSubspace:
    """The mobile base held at ``position`` (q[6:8] = position), the arm free (l = 2)."""
    normals = np.zeros((2, 8))
    normals[0, 6] = normals[1, 7] = 1.0
    return AffineSubspace(normals, position, name=name)


def handover() -> Problem:
    """Reach the waiting mobile robot, hand over while it drives around the post, retreat."""
    spec = load_spec("handover", "handover")
    plain = load_model("handover", "handover")
    ee, tray = site_id(plain, "ee"), site_id(plain, "tray")
    in_hand = scene_with_object(spec, OBJECT, "hand", plain.site_pos[ee], plain.site_quat[ee])
    on_tray = scene_with_object(spec, OBJECT, "mobile", plain.site_pos[tray], free_of=("hand",))
    limits = joint_limits(plain, 8)
    lower, upper = np.maximum(TASK_LOWER, limits[0]), np.minimum(TASK_UPPER, limits[1])
    arm = Kinematics(plain)
    home = inverse_kinematics(arm, [0.0, -0.2, 1.2, 0.0, 0.57, 0.0, *DOCK], START_HAND, upright=True)
    start = np.concatenate([home[:6], DOCK])
    goal = np.concatenate([home[:6], EXIT])

    def checker(model):
        return lambda start=None: MujocoValidityChecker(model, lower=lower, upper=upper)

    models = (in_hand, in_hand, on_tray)
    return Problem(
        name="handover",
        lower=lower,
        upper=upper,
        manifolds=(
            _parked(DOCK, "base parked at the dock"),
            Handover(Kinematics(plain, sites=("ee", "tray"))),
            _parked(EXIT, "base parked at the exit"),
        ),
        start=start,
        goal=goal,
        validity=tuple(checker(model) for model in models),
        learnable=1,
        dataset="handover",
        description="arm hands an upright object to a mobile robot, which drives around a post while both hold it",
        stage_names=("reach", "handover", "retreat"),
        plot=robot_plot(("handover", "handover"), models, azimuth=160.0, elevation=-35.0, distance=2.8),
    )
