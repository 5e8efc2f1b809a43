"""Record demonstrations as a person would: strokes of the gripper, tracked by differential IK.

A simulated operator moves the gripper site in task space, keeping it pointing down at the
working height ``ground_truth.HEIGHT``. Each stroke is a smooth curve through a few random
waypoints in x and y over the workspace in front of and beside the robot, with the yaw about the
vertical turning smoothly as it goes. The operator's hand is imperfect: a slow drift and a faster
tremor move the target by ``--hand-position-noise`` metres (standard deviation, per axis) and
tilt it by ``--hand-angle-noise`` radians (standard deviation, about each horizontal axis). With
``--outlier-share S`` each stroke begins with the tool being lowered onto the height and ends
with it being lifted off, tilted on the way: a share S of the recorded points, inside the
strokes' arrays, as a real recording contains them.

mink's differential IK (a FrameTask on the site, a PostureTask towards the home pose, the joint
limits; ``--collision-avoidance`` adds mink's collision avoidance limit) tracks the targets at
the controller rate, one QP per tick, integrating the joint velocities. Every tick is recorded,
with Gaussian encoder noise (``--joint-noise``). A stroke in which the robot touches anything is
drawn again. The recorder does not know the true constraint; ``ground_truth.py`` only scores the
result at the end.

The result is an ``.npz`` with one (T_i, 7) array per stroke, ``stroke_00``, ``stroke_01``, ...,
columns in the order of ``scene.ARM_JOINTS``. Run ``python record_strokes.py --help``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import mink
import mujoco
import numpy as np
from ground_truth import HEIGHT, true_errors
from scene import (
    ARM_JOINTS,
    EXAMPLE_DIR,
    GRIP_SITE,
    HOME_KEY,
    ROBOT_ROOT_BODY,
    SHELF_X,
    SHELF_Y,
    count_robot_contacts,
    robot_geoms,
    write_scene,
)
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from learned_constraints.atomic_files import atomic_write

#: The site's rotation when it points down with yaw 0: x along world x, z along -z.
_POINTING_DOWN = np.diag([1.0, -1.0, -1.0])
#: Where the operator does not go: the shelves' footprints, (x_low, x_high, y_low, y_high) [m]
#: relative to the robot's base. The arm reaches into a shelf from above, so its wrist would
#: strike the upper board; the operator keeps ``StrokeOptions.keep_out_margin`` away from them.
SHELF_FOOTPRINTS = (
    (SHELF_X - 0.2, SHELF_X + 0.2, SHELF_Y - 0.15, SHELF_Y + 0.15),
    (SHELF_X - 0.2, SHELF_X + 0.2, -SHELF_Y - 0.15, -SHELF_Y + 0.15),
)
#: Shares of the hand's noise variance that are slow drift and fast tremor (0.8^2 + 0.6^2 = 1).
_DRIFT, _TREMOR = 0.8, 0.6


@dataclass(frozen=True)
class StrokeOptions:
    """Settings of :func:`record_strokes`.

    Attributes:
        n_strokes: Number of strokes.
        points_per_stroke: T, configurations recorded per stroke (one per controller tick).
        seed: Seed of the strokes, the hand's noise and the encoder noise.
        height: Height at which the operator holds the site [m].
        hand_position_noise: Standard deviation of the hand's position error along each axis [m].
        hand_angle_noise: Standard deviation of the hand's tilt about each horizontal axis [rad].
        joint_noise: Standard deviation of the encoder noise on every joint [rad].
        outlier_share: Share of the recorded points that lower the tool onto the height (at the
            start of each stroke) or lift it off (at the end), in [0, 0.5].
        lift_height: How far above ``height`` the tool starts and ends a transition [m].
        lift_tilt: Largest tilt of the tool at the far end of a transition [rad].
        control_rate: Controller (and recording) rate [Hz].
        waypoints: Random waypoints per stroke; the path is a cubic spline through them.
        waypoint_step: Range of the distance between consecutive waypoints [m].
        yaw_step: Largest change of the yaw between consecutive waypoints [rad].
        radius_range: Distance range of the path from the robot's vertical axis [m].
        azimuth_range: Azimuth range of the path, about the vertical from the robot's x-axis [rad].
        keep_out_margin: Least distance of the path from the shelves' footprints [m].
        drift_time: Time scale of the hand's slow drift [s]; the tremor's is ``1 / control_rate`` x 1.5.
        posture_cost: Weight of the PostureTask towards the home pose (the FrameTask's is 1).
        ik_damping: Levenberg-Marquardt damping of mink's QP.
        collision_avoidance: Add mink's CollisionAvoidanceLimit between the robot and the scene.
        approach_ticks: Largest number of IK ticks to bring the site to a stroke's first target
            (within 1 mm); a stroke whose start is not reached is drawn again.
        max_redraws: Largest number of strokes drawn again before giving up.
        progress: Print a line per stroke.
    """

    n_strokes: int = 10
    points_per_stroke: int = 200
    seed: int = 0
    height: float = HEIGHT
    hand_position_noise: float = 0.003
    hand_angle_noise: float = 0.005
    joint_noise: float = 1e-3
    outlier_share: float = 0.0
    lift_height: float = 0.08
    lift_tilt: float = 0.3
    control_rate: float = 50.0
    waypoints: int = 4
    waypoint_step: tuple[float, float] = (0.08, 0.2)
    yaw_step: float = 0.6
    radius_range: tuple[float, float] = (0.25, 0.65)
    azimuth_range: tuple[float, float] = (-2.0, 2.0)
    keep_out_margin: float = 0.12
    drift_time: float = 1.0
    posture_cost: float = 1e-3
    ik_damping: float = 1e-3
    collision_avoidance: bool = False
    approach_ticks: int = 100
    max_redraws: int = 100
    progress: bool = True

    def __post_init__(self) -> None:
        positive = {
            "n_strokes": self.n_strokes,
            "lift_height": self.lift_height,
            "control_rate": self.control_rate,
            "yaw_step": self.yaw_step,
            "drift_time": self.drift_time,
            "approach_ticks": self.approach_ticks,
        }
        for name, value in positive.items():
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}.")
        if self.points_per_stroke < 10:
            raise ValueError(f"points_per_stroke must be >= 10, got {self.points_per_stroke}.")
        if self.waypoints < 2:
            raise ValueError(f"waypoints must be >= 2, got {self.waypoints}.")
        not_negative = {
            "hand_position_noise": self.hand_position_noise,
            "hand_angle_noise": self.hand_angle_noise,
            "joint_noise": self.joint_noise,
            "lift_tilt": self.lift_tilt,
            "keep_out_margin": self.keep_out_margin,
            "posture_cost": self.posture_cost,
            "ik_damping": self.ik_damping,
            "max_redraws": self.max_redraws,
        }
        for name, value in not_negative.items():
            if not value >= 0:
                raise ValueError(f"{name} must be >= 0, got {value}.")
        if not 0 <= self.outlier_share <= 0.5:
            raise ValueError(f"outlier_share must be in [0, 0.5], got {self.outlier_share}.")
        for name in ("waypoint_step", "radius_range", "azimuth_range"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(f"{name} must be (low, high) with low < high, got {getattr(self, name)}.")
        if self.radius_range[0] <= 0:
            raise ValueError(f"radius_range must lie above 0, got {self.radius_range}.")

    @property
    def transition_points(self) -> tuple[int, int]:
        """Points per stroke that lower the tool (at the start) and lift it (at the end)."""
        total = round(self.outlier_share * self.points_per_stroke)
        return (total + 1) // 2, total // 2


@dataclass(frozen=True)
class StrokeStatistics:
    """What :func:`record_strokes` reports besides the strokes.

    Attributes:
        transition: Per stroke, which points lower or lift the tool, shape (T_i,) bool.
        n_redrawn: Strokes drawn again because the robot touched something or could not reach the start.
        tracking_error: Per stroke, the distance between the site and its target at each recorded
            point, before the encoder noise, shape (T_i,) [m].
        seconds: Wall time of the recording [s].
    """

    transition: tuple[np.ndarray, ...]
    n_redrawn: int
    tracking_error: tuple[np.ndarray, ...]
    seconds: float


def _smooth_noise(rng: np.random.Generator, n: int, channels: int, sigma: float) -> np.ndarray:
    """Gaussian-filtered white noise of unit standard deviation per channel, shape (n, channels).

    Args:
        rng: The random generator.
        n: Samples.
        channels: Independent channels.
        sigma: Width of the Gaussian filter [samples].
    """
    noise = gaussian_filter1d(rng.standard_normal((n, channels)), sigma, axis=0, mode="reflect")
    return (noise - noise.mean(axis=0)) / np.maximum(noise.std(axis=0), 1e-12)


def _hand_noise(rng: np.random.Generator, n: int, options: StrokeOptions) -> tuple[np.ndarray, np.ndarray]:
    """The hand's position error, shape (n, 3) [m], and tilt about world x and y, shape (n, 2) [rad]."""
    slow = options.drift_time * options.control_rate
    drift, tremor = _smooth_noise(rng, n, 5, slow), _smooth_noise(rng, n, 5, 1.5)
    noise = _DRIFT * drift + _TREMOR * tremor
    return options.hand_position_noise * noise[:, :3], options.hand_angle_noise * noise[:, 3:]


def _in_workspace(xy: np.ndarray, options: StrokeOptions) -> np.ndarray:
    """Which points (x, y) relative to the base lie in the operator's workspace, shape (n,) bool.

    Args:
        xy: Points, shape (n, 2) [m].
        options: The radius and azimuth ranges and the margin around the shelves.
    """
    radius, azimuth = np.hypot(xy[:, 0], xy[:, 1]), np.arctan2(xy[:, 1], xy[:, 0])
    inside = (options.radius_range[0] <= radius) & (radius <= options.radius_range[1])
    inside &= (options.azimuth_range[0] <= azimuth) & (azimuth <= options.azimuth_range[1])
    margin = options.keep_out_margin
    for x_low, x_high, y_low, y_high in SHELF_FOOTPRINTS:
        near_x = (x_low - margin <= xy[:, 0]) & (xy[:, 0] <= x_high + margin)
        near_y = (y_low - margin <= xy[:, 1]) & (xy[:, 1] <= y_high + margin)
        inside &= ~(near_x & near_y)
    return inside


def _path(rng: np.random.Generator, options: StrokeOptions, home_yaw_offset: float) -> np.ndarray:
    """The hand's ideal path (x, y relative to the base, yaw) at each tick of a stroke, shape (T, 3).

    A cubic spline, at rest at both ends, through random waypoints whose consecutive distances lie in
    ``waypoint_step``; drawn again until every point of it lies in the workspace. The yaw follows the
    azimuth (as the base joint turns) plus a twist of the wrist that changes by up to ``yaw_step``
    from one waypoint to the next.
    """
    knots = np.linspace(0.0, 1.0, options.waypoints)
    ticks = np.linspace(0.0, 1.0, options.points_per_stroke)
    while True:
        radius, azimuth = rng.uniform(*options.radius_range), rng.uniform(*options.azimuth_range)
        steps = rng.uniform(*options.waypoint_step, size=options.waypoints - 1)
        directions = rng.uniform(-np.pi, np.pi, size=options.waypoints - 1)
        moves = steps[:, None] * np.column_stack([np.cos(directions), np.sin(directions)])
        xy = np.cumsum(np.vstack([[radius * np.cos(azimuth), radius * np.sin(azimuth)], moves]), axis=0)
        twist = np.cumsum(rng.uniform(-options.yaw_step, options.yaw_step, size=options.waypoints))
        yaw = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0])) + home_yaw_offset + twist
        path = CubicSpline(knots, np.column_stack([xy, yaw]), bc_type="clamped")(ticks)
        if _in_workspace(path[:, :2], options).all():
            return path


def _stroke_targets(
    rng: np.random.Generator, options: StrokeOptions, home_yaw_offset: float
) -> tuple[np.ndarray, np.ndarray]:
    """The hand's targets of one stroke as 4x4 site poses relative to the base, shape (T, 4, 4), and
    which of them lower or lift the tool, shape (T,) bool."""
    n = options.points_per_stroke
    path = _path(rng, options, home_yaw_offset)
    n_lower, n_lift = options.transition_points
    # 1 at the far end of a transition (lifted), 0 on the working height; a smooth (cosine) ramp between.
    lifted = np.zeros(n)
    lifted[:n_lower] = 0.5 * (1 + np.cos(np.pi * np.arange(n_lower) / n_lower))
    lifted[n - n_lift :] = 0.5 * (1 - np.cos(np.pi * (np.arange(n_lift) + 1) / n_lift))
    # The tool tilts as it comes and goes, about a random horizontal axis for each transition.
    approach, departure = rng.uniform(-np.pi, np.pi, size=2)
    tilt_direction = np.where(np.arange(n) < n / 2, approach, departure)
    position_noise, tilt_noise = _hand_noise(rng, n, options)
    tilt = tilt_noise + options.lift_tilt * lifted[:, None] * np.column_stack(
        [np.cos(tilt_direction), np.sin(tilt_direction)]
    )
    targets = np.tile(np.eye(4), (n, 1, 1))
    for row in range(n):
        cos_yaw, sin_yaw = np.cos(path[row, 2]), np.sin(path[row, 2])
        yaw = np.array([[cos_yaw, -sin_yaw, 0.0], [sin_yaw, cos_yaw, 0.0], [0.0, 0.0, 1.0]])
        tilt_vector = np.array([tilt[row, 0], tilt[row, 1], 0.0])  # rotation vector about a horizontal axis
        targets[row, :3, :3] = _rotation(tilt_vector) @ yaw @ _POINTING_DOWN
        targets[row, :3, 3] = [path[row, 0], path[row, 1], options.height + options.lift_height * lifted[row]]
        targets[row, :3, 3] += position_noise[row]
    return targets, lifted > 0


def _rotation(vector: np.ndarray) -> np.ndarray:
    """The rotation matrix of a rotation vector (Rodrigues), shape (3, 3)."""
    quaternion = np.empty(4)
    mujoco.mju_axisAngle2Quat(quaternion, vector / max(np.linalg.norm(vector), 1e-300), np.linalg.norm(vector))
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, quaternion)
    return matrix.reshape(3, 3)


class _Operator:
    """mink's differential IK on the scene, with everything but the arm frozen."""

    def __init__(self, model: mujoco.MjModel, options: StrokeOptions) -> None:
        self.model, self.options = model, options
        self.configuration = mink.Configuration(model)
        self.configuration.update_from_keyframe(HOME_KEY)
        self.home = self.configuration.q.copy()
        self.arm_qpos = np.array([model.joint(name).qposadr[0] for name in ARM_JOINTS])
        arm_dofs = {int(model.joint(name).dofadr[0]) for name in ARM_JOINTS}
        self.frame_task = mink.FrameTask(GRIP_SITE, "site", position_cost=1.0, orientation_cost=1.0)
        self.posture_task = mink.PostureTask(model, cost=options.posture_cost)
        self.posture_task.set_target(self.home)
        self.constraints = [mink.DofFreezingTask(model, [i for i in range(model.nv) if i not in arm_dofs])]
        self.limits: list[mink.Limit] = [mink.ConfigurationLimit(model)]
        if options.collision_avoidance:
            robot = robot_geoms(model)
            collidable = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
            robot_ids = np.flatnonzero(robot & collidable).tolist()
            scene_ids = np.flatnonzero(~robot & collidable & (model.geom_bodyid != model.body("cup").id)).tolist()
            self.limits.append(
                mink.CollisionAvoidanceLimit(
                    model,
                    [(robot_ids, scene_ids)],
                    minimum_distance_from_collisions=0.01,
                    collision_detection_distance=0.05,
                )  # fmt: skip
            )
        self.site = model.site(GRIP_SITE).id
        self.dt = 1.0 / options.control_rate

    def reset(self) -> None:
        """Back to the home pose."""
        self.configuration.update(self.home)

    def tick(self, target: np.ndarray) -> float:
        """One controller tick towards ``target`` (4x4 site pose); returns the remaining position error [m]."""
        self.frame_task.set_target(mink.SE3.from_matrix(target))
        velocity = mink.solve_ik(
            self.configuration, [self.frame_task, self.posture_task], self.dt, solver="daqp",
            damping=self.options.ik_damping, limits=self.limits, constraints=self.constraints,
        )  # fmt: skip
        self.configuration.integrate_inplace(velocity, self.dt)
        return float(np.linalg.norm(self.configuration.data.site_xpos[self.site] - target[:3, 3]))

    @property
    def arm(self) -> np.ndarray:
        """The arm's joint values, shape (d,) [rad]."""
        return self.configuration.q[self.arm_qpos]


def record_strokes(
    model: mujoco.MjModel, options: StrokeOptions | None = None
) -> tuple[list[np.ndarray], StrokeStatistics]:
    """Record strokes of the gripper held pointing down at a fixed height by a simulated operator.

    Args:
        model: The compiled scene (the joints that are not planned are held at its ``home`` keyframe).
        options: Settings; default ``StrokeOptions()``.

    Returns:
        The strokes, one array of shape (T_i, d) [rad] each, columns in the order of
        ``scene.ARM_JOINTS``, and :class:`StrokeStatistics`.

    Raises:
        RuntimeError: More than ``options.max_redraws`` strokes touched something or could not reach
            their start.
    """
    options = StrokeOptions() if options is None else options
    started = time.perf_counter()
    rng = np.random.default_rng(options.seed)
    operator = _Operator(model, options)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(HOME_KEY).id)
    robot_geom_mask = robot_geoms(model)
    home_rotation = operator.configuration.data.site_xmat[operator.site].reshape(3, 3)
    base = operator.configuration.data.xpos[model.body(ROBOT_ROOT_BODY).id]
    site_home = operator.configuration.data.site_xpos[operator.site] - base
    home_yaw_offset = np.arctan2(home_rotation[1, 0], home_rotation[0, 0]) - np.arctan2(site_home[1], site_home[0])
    strokes: list[np.ndarray] = []
    transitions: list[np.ndarray] = []
    tracking: list[np.ndarray] = []
    n_redrawn = 0
    while len(strokes) < options.n_strokes:
        targets, transition = _stroke_targets(rng, options, home_yaw_offset)
        targets[:, :2, 3] += base[:2]
        operator.reset()
        # The operator brings the tool to the stroke's start first; that part is not recorded.
        reached = any(operator.tick(targets[0]) < 1e-3 for _ in range(options.approach_ticks))
        Q = np.empty((len(targets), len(ARM_JOINTS)))
        error = np.empty(len(targets))
        for row, target in enumerate(targets):
            error[row] = operator.tick(target)
            Q[row] = operator.arm
        Q += rng.normal(0.0, options.joint_noise, size=Q.shape)
        touching = 0
        for q in Q:
            data.qpos[operator.arm_qpos] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
            touching += count_robot_contacts(data, robot_geom_mask) > 0
        if touching or not reached:
            n_redrawn += 1
            if options.progress:
                why = f"touched the scene at {touching} of {len(Q)} points" if touching else "could not reach its start"
                print(f"  a stroke {why}; drawing it again", flush=True)
            if n_redrawn > options.max_redraws:
                raise RuntimeError(
                    f"{n_redrawn} strokes touched the scene or could not reach their start; narrow radius_range "
                    "or azimuth_range to free, reachable space, or set collision_avoidance."
                )
            continue
        strokes.append(Q)
        transitions.append(transition)
        tracking.append(error)
        if options.progress:
            print(
                f"  stroke {len(strokes):>2d} / {options.n_strokes}: {len(Q)} points, median tracking error "
                f"{np.median(error) * 1e3:.1f} mm, {time.perf_counter() - started:.1f} s",
                flush=True,
            )
    statistics = StrokeStatistics(tuple(transitions), n_redrawn, tuple(tracking), time.perf_counter() - started)
    return strokes, statistics


def save_strokes(path: str | Path, strokes: list[np.ndarray]) -> None:
    """Write the strokes to ``path`` as ``.npz`` (``stroke_00``, ``stroke_01``, ...), atomically."""
    with atomic_write(path, "wb") as handle:
        np.savez(handle, **{f"stroke_{index:02d}": stroke for index, stroke in enumerate(strokes)})


def error_summary(model: mujoco.MjModel, strokes: list[np.ndarray], transition: list[np.ndarray]) -> dict[str, dict]:
    """The strokes' true errors (``ground_truth.true_errors``), on the height and in transitions.

    Returns:
        For ``"on height"`` and ``"transition"``: ``n`` (points), ``median_position``,
        ``max_position`` [m], ``median_angle`` and ``max_angle`` [rad] (NaN when n is 0).
    """
    position, angle = true_errors(model, np.concatenate(strokes))
    is_transition = np.concatenate(transition)
    summary = {}
    for label, chosen in (("on height", ~is_transition), ("transition", is_transition)):
        row: dict[str, float] = {"n": int(chosen.sum())}
        for name, values in (("position", position[chosen]), ("angle", angle[chosen])):
            row[f"median_{name}"] = float(np.median(values)) if values.size else float("nan")
            row[f"max_{name}"] = float(values.max()) if values.size else float("nan")
        summary[label] = row
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = StrokeOptions()
    parser.add_argument("--n-strokes", type=int, default=defaults.n_strokes, help="strokes (default %(default)s)")
    parser.add_argument(
        "--points-per-stroke", type=int, default=defaults.points_per_stroke, help="T per stroke (default %(default)s)"
    )
    parser.add_argument("--seed", type=int, default=defaults.seed, help="seed (default %(default)s)")
    parser.add_argument(
        "--hand-position-noise", type=float, default=defaults.hand_position_noise, metavar="M",
        help="the hand's position error, standard deviation per axis [m] (default %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--hand-angle-noise", type=float, default=defaults.hand_angle_noise, metavar="RAD",
        help="the hand's tilt, standard deviation about each horizontal axis [rad] (default %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--joint-noise", type=float, default=defaults.joint_noise, metavar="RAD",
        help="encoder noise, standard deviation [rad] (default %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--outlier-share", type=float, default=defaults.outlier_share, metavar="S",
        help="share of the points that lower or lift the tool, in [0, 0.5] (default %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--collision-avoidance", action="store_true", help="add mink's collision avoidance limit (slower)"
    )
    parser.add_argument(
        "--scene", type=Path, default=EXAMPLE_DIR / "scene.xml",
        help="scene file, written by scene.py if missing (default: %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=EXAMPLE_DIR / "strokes.npz", help="output .npz (default: %(default)s)"
    )
    args = parser.parse_args()
    try:
        options = StrokeOptions(
            n_strokes=args.n_strokes, points_per_stroke=args.points_per_stroke, seed=args.seed,
            hand_position_noise=args.hand_position_noise, hand_angle_noise=args.hand_angle_noise,
            joint_noise=args.joint_noise, outlier_share=args.outlier_share,
            collision_avoidance=args.collision_avoidance,
        )  # fmt: skip
    except ValueError as error:
        parser.error(str(error))

    if not args.scene.exists():
        print(f"Writing the scene {write_scene(args.scene.parent)}")
    model = mujoco.MjModel.from_xml_path(str(args.scene))
    print(f"Recording {options.n_strokes} strokes of {options.points_per_stroke} points, '{GRIP_SITE}' pointing down "
          f"at {options.height:g} m:")  # fmt: skip
    strokes, statistics = record_strokes(model, options)
    save_strokes(args.out, strokes)
    print(f"Wrote {args.out}: {len(strokes)} strokes, {sum(map(len, strokes))} points, in {statistics.seconds:.1f} s "
          f"({statistics.n_redrawn} strokes drawn again after touching the scene). True errors:")  # fmt: skip
    for label, row in error_summary(model, strokes, statistics.transition).items():
        if row["n"]:
            print(
                f"  {label:>10s}: {row['n']:>5d} points; height median {row['median_position'] * 1e3:.2f} mm, "
                f"worst {row['max_position'] * 1e3:.2f} mm; tilt median {np.degrees(row['median_angle']):.2f} deg, "
                f"worst {np.degrees(row['max_angle']):.2f} deg"
            )


if __name__ == "__main__":
    main()
