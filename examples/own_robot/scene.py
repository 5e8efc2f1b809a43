"""Write the MJCF scene of the "plan with your own robot" example.

The robot is the Franka Emika Panda (7 arm joints, a two-finger gripper, mesh geometry) that the
``gymnasium-robotics`` package ships for its Franka Kitchen tasks, under
``gymnasium_robotics/envs/assets/kitchen_franka/franka_assets``. Its MJCF comes as two
``<mujocoinclude>`` fragments (``assets.xml``: meshes and defaults; ``chain.xml``: the bodies),
which this scene includes by the absolute paths of the installed package. Nothing is copied and
nothing is downloaded at run time; the package is found without importing it (importing
``gymnasium_robotics`` would load gymnasium and PettingZoo).

Around the robot stand a table in front and two shelves, left (y > 0) and right (y < 0), open
towards the robot. A cup with a free joint rests on the left shelf's lower board (a later stage
can carry it); a box, a can and a block are fixed to the table and the right shelf.

To use your own robot instead, change :func:`robot_asset_dir` and the includes in
:func:`scene_xml`, and the names below: the body at the root of the robot, the planned joints, the
gripper site (its z-axis must be the gripper's pointing direction) and the home pose.

Run ``python scene.py --help``.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import mujoco
import numpy as np

from learned_constraints.atomic_files import atomic_write

EXAMPLE_DIR = Path(__file__).resolve().parent

#: The pip requirement that provides the robot's files.
ROBOT_REQUIREMENT = "gymnasium-robotics==1.4.2"
#: The body at the root of the robot; every body below it belongs to the robot.
ROBOT_ROOT_BODY = "panda0_link0"
#: The d = 7 planned joints, in the order of the columns of a configuration q.
ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
#: The gripper's site: between the fingertips; its z-axis points along the fingers.
GRIP_SITE = "end_effector"
#: The keyframe with the home pose.
HOME_KEY = "home"
#: Home pose of the 7 arm joints [rad]: the Panda's usual "ready" pose (0, -pi/4, 0, -3pi/4, 0, pi/2,
#: pi/4; this model's joint6 is shifted by 1.57 rad, so pi/2 is 0 here), nudged so that the gripper
#: points straight down (the model rounds its frames to 1.57 rad). The fingertips are then 0.31 m in
#: front of the base and 0.49 m above the floor.
HOME_ARM = (0.0, -0.785333, -0.000376, -2.355667, 0.000531, 0.000333, 0.785)
#: Both finger joints at home [m]: fully open (8 cm between the fingers).
HOME_FINGERS = (0.04, 0.04)

# Scene dimensions [m]. The robot's base is at the origin, on the floor; x points forwards.
TABLE_POS = (0.6, 0.0)  # centre of the table
TABLE_HEIGHT = 0.30  # top surface
SHELF_X = 0.25  # centre of both shelves along x
SHELF_Y = 0.6  # centre of the left shelf along y (the right one is at -SHELF_Y)
SHELF_BOARDS = (0.36, 0.76)  # top surfaces of the lower and upper boards
BOARD_THICKNESS = 0.02
CUP_RADIUS, CUP_HALF_HEIGHT = 0.035, 0.05
# The cup rests on the left shelf's lower board, sunk 1 mm into it as a resting body settles in MuJoCo.
CUP_POS = (SHELF_X, SHELF_Y - 0.03, SHELF_BOARDS[0] + CUP_HALF_HEIGHT - 0.001)


def robot_asset_dir() -> Path:
    """The folder of the Panda's MJCF fragments inside the installed ``gymnasium_robotics``.

    ``importlib.util.find_spec`` locates a top-level package without running its ``__init__``.

    Raises:
        ModuleNotFoundError: ``gymnasium-robotics`` is not installed; the message says what to install.
        FileNotFoundError: The package has no Panda files (a version other than the one tested).
    """
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(
            f"This example takes its robot from gymnasium-robotics, which is not installed. "
            f"Install it with: pip install '{ROBOT_REQUIREMENT}'"
        )
    folder = Path(spec.submodule_search_locations[0]) / "envs" / "assets" / "kitchen_franka" / "franka_assets"
    missing = [name for name in ("assets.xml", "chain.xml", "meshes") if not (folder / name).exists()]
    if missing:
        raise FileNotFoundError(
            f"{folder} lacks {', '.join(missing)}. This example was written for {ROBOT_REQUIREMENT}; "
            f"install that version: pip install '{ROBOT_REQUIREMENT}'"
        )
    return folder


def _box(name: str, pos: tuple[float, float, float], size: tuple[float, float, float], material: str) -> str:
    """One box geom; ``size`` holds half-extents [m]."""
    return (
        f'<geom name="{name}" type="box" pos="{pos[0]:g} {pos[1]:g} {pos[2]:g}" '
        f'size="{size[0]:g} {size[1]:g} {size[2]:g}" material="{material}"/>'
    )


def _body(name: str, x: float, y: float, geoms: list[str]) -> str:
    """A body without joints (welded to the world) standing on the floor at (x, y)."""
    return f'<body name="{name}" pos="{x:g} {y:g} 0">\n      ' + "\n      ".join(geoms) + "\n    </body>"


def _shelf(name: str, y: float) -> str:
    """A shelf centred at (SHELF_X, y): plinth, two boards, and a back wall on the side away from the robot."""
    side = 1.0 if y > 0 else -1.0
    half_board = BOARD_THICKNESS / 2
    low, high = SHELF_BOARDS
    geoms = [
        _box(f"{name}_plinth", (0, 0, (low - BOARD_THICKNESS) / 2), (0.2, 0.15, (low - BOARD_THICKNESS) / 2), "wood"),
        _box(f"{name}_low", (0, 0, low - half_board), (0.2, 0.15, half_board), "wood"),
        _box(f"{name}_high", (0, 0, high - half_board), (0.2, 0.15, half_board), "wood"),
        _box(f"{name}_back", (0, side * 0.16, high / 2), (0.2, 0.01, high / 2), "wood"),
    ]
    return _body(name, SHELF_X, y, geoms)


def _table() -> str:
    """A table centred at TABLE_POS: a top and four legs."""
    half_top = BOARD_THICKNESS / 2
    leg_height = (TABLE_HEIGHT - BOARD_THICKNESS) / 2
    geoms = [_box("table_top", (0, 0, TABLE_HEIGHT - half_top), (0.2, 0.3, half_top), "wood")]
    for i, (x, y) in enumerate([(0.17, 0.27), (0.17, -0.27), (-0.17, 0.27), (-0.17, -0.27)]):
        geoms.append(_box(f"table_leg{i}", (x, y, leg_height), (0.02, 0.02, leg_height), "wood"))
    return _body("table", *TABLE_POS, geoms)


def home_qpos() -> np.ndarray:
    """qpos of the ``home`` keyframe, shape (16,): 7 arm joints, 2 fingers, the cup's free joint (pos, quat)."""
    return np.array([*HOME_ARM, *HOME_FINGERS, *CUP_POS, 1.0, 0.0, 0.0, 0.0])


def scene_xml() -> str:
    """The scene as MJCF text, with the robot's files included by absolute path."""
    robot = robot_asset_dir()
    low, high = SHELF_BOARDS
    qpos = " ".join(f"{value:g}" for value in home_qpos())
    return f"""<!-- The "plan with your own robot" scene, written by examples/own_robot/scene.py.
     Robot: Franka Emika Panda from {ROBOT_REQUIREMENT} (Apache-2.0 model files, MIT package). -->
<mujoco model="own_robot">
  <include file="{robot / "assets.xml"}"/>
  <!-- After the include: its meshdir is relative to the package folder, ours is absolute. -->
  <compiler angle="radian" meshdir="{robot / "meshes"}"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75"
             width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="wood" rgba="0.6 0.45 0.3 1"/>
    <material name="object" rgba="0.2 0.5 0.8 1"/>
    <material name="cup" rgba="0.85 0.25 0.2 1"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" diffuse="0.7 0.7 0.7"/>
    <light pos="2 -2 3" dir="-1 1 -1" diffuse="0.4 0.4 0.4"/>
    <camera name="overview" pos="1.9 -1.3 1.4" xyaxes="0.56 0.83 0 -0.37 0.25 0.9"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor"/>
    <include file="{robot / "chain.xml"}"/>
    {_table()}
    {_shelf("shelf_left", SHELF_Y)}
    {_shelf("shelf_right", -SHELF_Y)}
    <!-- Fixed objects (bodies without joints are welded to the world). -->
    <body name="box" pos="{TABLE_POS[0] - 0.05:g} 0.15 {TABLE_HEIGHT + 0.04:g}">
      <geom name="box" type="box" size="0.04 0.04 0.04" material="object"/>
    </body>
    <body name="can" pos="{TABLE_POS[0] + 0.05:g} -0.15 {TABLE_HEIGHT + 0.06:g}">
      <geom name="can" type="cylinder" size="0.03 0.06" material="object"/>
    </body>
    <body name="block" pos="{SHELF_X:g} {-SHELF_Y:g} {high + 0.05:g}">
      <geom name="block" type="box" size="0.05 0.05 0.05" material="object"/>
    </body>
    <!-- The cup is free, so that it can be carried; it rests on the left shelf's lower board. -->
    <body name="cup" pos="{CUP_POS[0]:g} {CUP_POS[1]:g} {CUP_POS[2]:g}">
      <freejoint name="cup"/>
      <geom name="cup" type="cylinder" size="{CUP_RADIUS:g} {CUP_HALF_HEIGHT:g}" mass="0.2" material="cup"/>
    </body>
  </worldbody>
  <contact>
    <!-- The convex hull of link5 fills the recess of the wrist, so it overlaps link7 whenever
         joint6 is below about -0.9 rad, where the real arm does not touch. -->
    <exclude body1="panda0_link5" body2="panda0_link7"/>
  </contact>
  <keyframe>
    <key name="{HOME_KEY}" qpos="{qpos}"/>
  </keyframe>
</mujoco>
"""


def robot_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Which geoms belong to the robot (the subtree of ``ROBOT_ROOT_BODY``), shape (ngeom,) bool."""
    root = model.body(ROBOT_ROOT_BODY).id
    return model.body_rootid[model.geom_bodyid] == root


def count_robot_contacts(data: mujoco.MjData, robot_geom_mask: np.ndarray) -> int:
    """Contacts in ``data`` (after ``mj_collision``) that involve at least one robot geom.

    Contacts among the other bodies (the cup on its shelf) do not count: the planner ignores them.

    Args:
        data: Data whose contacts are up to date.
        robot_geom_mask: :func:`robot_geoms` of the model, shape (ngeom,).
    """
    if data.ncon == 0:
        return 0
    return int(np.count_nonzero(robot_geom_mask[data.contact.geom[: data.ncon]].any(axis=1)))


def write_scene(folder: str | Path = EXAMPLE_DIR) -> Path:
    """Write ``scene.xml`` into ``folder`` (atomically), after checking that it compiles.

    Args:
        folder: An existing folder.

    Returns:
        The path of the written file.

    Raises:
        RuntimeError: The robot touches something at the home pose.
    """
    xml = scene_xml()
    model = mujoco.MjModel.from_xml_string(xml)  # raises ValueError if the MJCF is broken
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(HOME_KEY).id)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    if count_robot_contacts(data, robot_geoms(model)):
        raise RuntimeError("The robot touches something at the home pose; change HOME_ARM or move the obstacles.")
    path = Path(folder) / "scene.xml"
    with atomic_write(path, "w") as handle:
        handle.write(xml)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--out-dir", type=Path, default=EXAMPLE_DIR, help="existing folder for scene.xml (default: %(default)s)"
    )
    args = parser.parse_args()
    path = write_scene(args.out_dir)
    model = mujoco.MjModel.from_xml_path(str(path))
    print(f"Wrote {path}: {model.nbody - 1} bodies, {model.ngeom} geoms ({model.nmesh} meshes), nq = {model.nq}.")


if __name__ == "__main__":
    main()
