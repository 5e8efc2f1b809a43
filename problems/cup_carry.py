"""The cup-carry problem: the 6-DOF arm takes a cup from the left shelf to the right one, upright.

Scene ``arm6/cup_carry.xml``: two shelves open towards the robot (lower boards at 0.40 m, upper
boards at 0.71 m). The cup (radius 0.035 m, height 0.1 m) stands on
the left lower board; it must end on the right lower board, upright all the way while it is held.

Stages (SMP plans stage i on manifolds[i] until it reaches manifolds[i+1]):

0. ``reach`` on ``EndEffectorUpright``: the hand, held level (an upright side grasp), moves from
   its start in front of the robot into the left shelf around the cup; it ends where it also
   satisfies stage 1's constraint, i.e. at the grasp pose. (A truly free reach would need a
   co-dimension-0 stage; the level hand is what a side grasp needs anyway.) Free space: the cup is
   an obstacle in the world, except for the hand that closes around it.
1. ``grasp`` on ``EndEffectorAtPoint(pick)``: the hand at the cup, any orientation; its transition
   to the carry manifold is the grasp pose itself, so this stage is (nearly) empty: it marks the
   moment the cup becomes attached. Free space: the cup moves with the hand.
2. ``carry`` on ``EndEffectorUpright`` (the Orient dataset's manifold, the learnable stage) until
   the hand is at the place point on the right shelf. The cup moves with the hand and must avoid
   the shelves and the arm.
3. ``place`` on ``EndEffectorAtPoint(place)``: the hand stays at the place point and moves to the
   goal pose (the mirror image of the grasp pose). The cup is back in the world, at the place point.
"""

from __future__ import annotations

import numpy as np

from .attached_objects import ObjectShape, scene_with_object
from .problem import Problem
from .rendering import robot_plot
from .robot_manifolds import EndEffectorAtPoint, EndEffectorUpright, inverse_kinematics
from .robots import Kinematics, joint_limits, load_model, load_spec, site_id
from .validity import MujocoValidityChecker

CUP = ObjectShape("cup", "cylinder", (0.035, 0.05))
PICK = np.array([0.55, 0.6, 0.455])  # [m], cup centre on the left board (5 mm above it)
PLACE = PICK * np.array([1.0, -1.0, 1.0])  # the mirror image on the right board
START_HAND = np.array([0.35, 0.0, 0.8])  # [m], the hand in front of the robot, level
MIRROR = np.array([-1.0, 1.0, 1.0, -1.0, 1.0, -1.0])  # joint signs of the pose mirrored in y
# The task's joint box, inside the arm's limits: the elbow stays on one side (j3 >= 0) and the
# full-turn joints within +-1.6 rad, which keeps OMPL's samples (and geodesics) in the useful region.
TASK_LOWER = np.array([-1.6, -1.2, 0.0, -1.6, -2.2, -1.6])
TASK_UPPER = np.array([1.6, 1.5, 2.6, 1.6, 2.2, 1.6])


def cup_carry() -> Problem:
    """Reach, grasp, carry upright, place: four stages on the 6-DOF arm."""
    spec = load_spec("arm6", "cup_carry")
    plain = load_model("arm6", "cup_carry")
    ee = site_id(plain, "ee")
    cup_at_pick = scene_with_object(spec, CUP, None, PICK, free_of=("hand",))
    cup_in_hand = scene_with_object(spec, CUP, "hand", plain.site_pos[ee], plain.site_quat[ee])
    cup_at_place = scene_with_object(spec, CUP, None, PLACE, free_of=("hand",))
    limits = joint_limits(plain, 6)
    lower, upper = np.maximum(TASK_LOWER, limits[0]), np.minimum(TASK_UPPER, limits[1])
    kinematics = Kinematics(plain)
    start = inverse_kinematics(kinematics, [0.0, -0.2, 1.2, 0.0, 0.57, 0.0], START_HAND, upright=True)
    grasp = inverse_kinematics(kinematics, [0.83, 0.3, 1.0, 0.0, 0.27, 0.0], PICK, upright=True)
    goal = grasp * MIRROR

    def checker(model):
        return lambda start=None: MujocoValidityChecker(model, lower=lower, upper=upper)

    models = (cup_at_pick, cup_in_hand, cup_in_hand, cup_at_place)
    return Problem(
        name="cup-carry",
        lower=lower,
        upper=upper,
        manifolds=(
            EndEffectorUpright(Kinematics(plain)),
            EndEffectorAtPoint(Kinematics(plain), PICK, name="grasp"),
            EndEffectorUpright(Kinematics(plain)),
            EndEffectorAtPoint(Kinematics(plain), PLACE, name="place"),
        ),
        start=start,
        goal=goal,
        validity=tuple(checker(model) for model in models),
        learnable=2,
        dataset="orient",
        description="6-DOF arm: reach (hand level), grasp, carry the cup upright out of one shelf and into the other, "
        "place",
        stage_names=("reach", "grasp", "carry upright", "place"),
        plot=robot_plot(("arm6", "cup_carry"), models, azimuth=0.0, elevation=-40.0, distance=2.2),
    )
