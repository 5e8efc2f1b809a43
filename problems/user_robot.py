"""A user's own MuJoCo robot and scene: planned joints chosen by name, collision checking, pictures.

The model is the user's MJCF (or a URDF that MuJoCo compiles); ``<include>`` files and meshes are
found the way MuJoCo finds them, relative to the model file. The d planned joints, named in
configuration order, must be hinge or slide joints with a range; every other joint stays at the
base configuration (a keyframe's ``qpos``, or the model's ``qpos0``).

What counts as a collision (:class:`UserValidityChecker`):

- a contact that involves a *moved* body (one whose pose depends on a planned joint) or an attached
  body; contacts among the scene's other bodies (a box resting on its shelf) are ignored. Which
  pairs of geoms make contacts at all, self-collisions included, is the model's business
  (``contype``/``conaffinity``, ``<exclude>``, parent-child filtering); every contact MuJoCo reports
  (``dist < margin + gap``) counts, so margins act as safety distances.
- An :class:`Attachment` moves a free-joint body rigidly with a moved body (its carrier, ``to``)
  during a stage. Its contacts with the carrier's *rigid group* are ignored: the carrier and every
  body connected to it through unplanned joints only (fingers on slide joints of a gripper, fixed at
  the base configuration, belong to the hand's group). Its contacts with the scene geoms it touches
  at rest (its support) are allowed down to the penetration they have at rest plus
  ``SUPPORT_TOLERANCE``, so lifting it off is fine and pushing it through is not; any other
  contact of it is a collision.
- The attached body's pose relative to its carrier is the one it has at ``grasp`` (the
  configuration where the stage begins) with the body at rest (its pose in the base configuration).
  With ``grasp=None`` every queried configuration is its own grasp moment: the body stays at rest,
  which is how a transition into the carrying stage is checked.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import InvalidData, InvalidOption, unknown_name_error
from learned_constraints.validation import check_samples

from .validity import MujocoValidityChecker

SUPPORT_TOLERANCE = 1e-3  # [m], extra penetration an attached body may have with its support
_JOINT_TYPES = {int(kind): name.removeprefix("mjJNT_").lower() for name, kind in mujoco.mjtJoint.__members__.items()}


@dataclass(frozen=True)
class Attachment:
    """A body that moves rigidly with a body of the robot during one stage.

    Attributes:
        body: A body with a free joint (``<freejoint/>``), e.g. a cup resting on a shelf.
        to: A body moved by the planned joints, e.g. the hand.
    """

    body: str
    to: str

    def __post_init__(self) -> None:
        for field in ("body", "to"):
            value = getattr(self, field)
            if not isinstance(value, str) or not value:
                raise InvalidOption(f"Attachment.{field} must be a body name, got {value!r}.")
        if self.body == self.to:
            raise InvalidOption(f"Attachment: body '{self.body}' cannot be attached to itself.")


@dataclass(frozen=True)
class _ResolvedAttachment:
    body: int  # id of the attached body
    carrier: int  # id of the body it moves with
    qpos_address: int  # first of its free joint's 7 qpos entries (pos, quat)
    geoms: np.ndarray  # (ngeom,) bool: geoms of the attached body and its subtree
    carrier_geoms: np.ndarray  # (ngeom,) bool: geoms of the carrier's rigid group


def _one_line(message: object) -> str:
    return " ".join(str(message).split())


class UserRobot:
    """A user's MuJoCo model with named planned joints.

    Args:
        mjcf: Path of the MJCF file (or a URDF MuJoCo compiles).
        joints: Names of the d planned joints, in configuration order.
        keyframe: Index or name of the keyframe whose ``qpos`` fixes the unplanned joints (and the
            resting poses of free bodies); default: the model's ``qpos0``.

    Attributes:
        model: The compiled model.
        path: The model file.
        joint_names: The d planned joints.
        ambient_dim: d, the ambient dimension.
        qpos_indices: Where each coordinate of q goes in ``qpos``, shape (d,).
        lower: Lowest q, from the model's ``jnt_range``, shape (d,) [rad or m].
        upper: Highest q, shape (d,) [rad or m].
        base_qpos: The configuration of every other joint, shape (nq,).
        moved_bodies: Sorted ids of the bodies whose pose depends on a planned joint.

    Raises:
        InvalidData: The file is missing, or MuJoCo cannot compile it (its message, on one line).
        UnknownName: An unknown joint or keyframe name; the message lists the model's.
        InvalidOption: No joints, a repeated joint, a joint that is not a hinge or slide or has no
            range, or a keyframe index out of range.
    """

    def __init__(self, mjcf: str | os.PathLike, joints: Sequence[str], keyframe: int | str | None = None) -> None:
        self.path = Path(mjcf)
        if not self.path.is_file():
            raise InvalidData(f"Robot model '{self.path}' does not exist. Give the path of an MJCF or URDF file.")
        try:
            self.model = mujoco.MjModel.from_xml_path(str(self.path))
        except ValueError as error:
            raise InvalidData(f"MuJoCo cannot compile '{self.path}': {_one_line(error)}") from None
        self.joint_names = self._check_joint_names(joints)
        joint_ids = [self._joint_id(name) for name in self.joint_names]
        self.ambient_dim = len(joint_ids)
        self.qpos_indices = self.model.jnt_qposadr[joint_ids].astype(np.int64)
        self.lower = self.model.jnt_range[joint_ids, 0].copy()
        self.upper = self.model.jnt_range[joint_ids, 1].copy()
        self.base_qpos = self._base_qpos(keyframe)
        planned_body = np.zeros(self.model.nbody, dtype=bool)
        planned_body[self.model.jnt_bodyid[joint_ids]] = True
        moved = planned_body.copy()
        for body in range(1, self.model.nbody):  # a parent's id is smaller than its children's
            moved[body] |= moved[self.model.body_parentid[body]]
        self.moved_bodies = np.flatnonzero(moved)
        self._planned_body = planned_body
        self._checkers: dict[tuple[Attachment, ...], UserValidityChecker] = {}

    # ---- construction ------------------------------------------------------------------------
    @staticmethod
    def _check_joint_names(joints: Sequence[str]) -> tuple[str, ...]:
        if isinstance(joints, str) or not all(isinstance(name, str) for name in joints):
            raise InvalidOption(f"joints must be a list of joint names, got {joints!r}.")
        names = tuple(joints)
        if not names:
            raise InvalidOption("joints is empty: name at least one joint of the model to plan.")
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise InvalidOption(f"joints lists {', '.join(repeated)} more than once; name each planned joint once.")
        return names

    def _joint_id(self, name: str) -> int:
        model = self.model
        index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if index < 0:
            available = [model.joint(i).name for i in range(model.njnt) if model.joint(i).name]
            raise unknown_name_error("joint", name, available)
        kind = int(model.jnt_type[index])
        if _JOINT_TYPES[kind] not in ("hinge", "slide"):
            raise InvalidOption(
                f"Joint '{name}' is a {_JOINT_TYPES[kind]} joint; a planned joint must be a hinge or a slide."
            )
        if not model.jnt_limited[index]:
            raise InvalidOption(
                f"Joint '{name}' has no range; a planned joint needs one: give it range=\"lower upper\" in the MJCF."
            )
        return int(index)

    def _base_qpos(self, keyframe: int | str | None) -> np.ndarray:
        model = self.model
        if keyframe is None:
            return model.qpos0.copy()
        if isinstance(keyframe, str):
            index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
            if index < 0:
                raise unknown_name_error("keyframe", keyframe, [model.key(i).name for i in range(model.nkey)])
            return model.key_qpos[index].copy()
        if isinstance(keyframe, bool) or not isinstance(keyframe, (int, np.integer)):
            raise InvalidOption(f"keyframe must be an index, a name or None, got {keyframe!r}.")
        if not 0 <= keyframe < model.nkey:
            raise InvalidOption(
                f"Keyframe {keyframe} does not exist: the model has {model.nkey} keyframe(s), "
                f"numbered from 0. Give an index below {model.nkey}, a keyframe name, or none."
            )
        return model.key_qpos[keyframe].copy()

    # ---- names and bodies ----------------------------------------------------------------------
    def body_name(self, body: int) -> str:
        """Name of body ``body`` (``body <id>`` when it has none)."""
        return self.model.body(body).name or f"body {body}"

    def _body_id(self, name: str) -> int:
        index = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if index < 0:
            raise unknown_name_error("body", name, [self.model.body(i).name for i in range(self.model.nbody)])
        return int(index)

    def _subtree(self, root: int, stop_at_planned: bool = False) -> np.ndarray:
        """(nbody,) bool: ``root`` and its descendants (not entering bodies with a planned joint)."""
        inside = np.zeros(self.model.nbody, dtype=bool)
        inside[root] = True
        for body in range(root + 1, self.model.nbody):
            if inside[self.model.body_parentid[body]] and not (stop_at_planned and self._planned_body[body]):
                inside[body] = True
        return inside

    def _resolve(self, attachment: Attachment) -> _ResolvedAttachment:
        model = self.model
        body, carrier = self._body_id(attachment.body), self._body_id(attachment.to)
        free = [
            j
            for j in range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
            if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)
        ]
        if not free:
            raise InvalidOption(
                f"Body '{attachment.body}' has no free joint, so it cannot be attached: give it <freejoint/> "
                "in the MJCF (a child of <worldbody>; it rests where its pos/quat or the keyframe puts it)."
            )
        if carrier not in self.moved_bodies:
            moved = ", ".join(self.body_name(b) for b in self.moved_bodies)
            raise InvalidOption(
                f"Body '{attachment.to}' does not move with the planned joints, so '{attachment.body}' cannot be "
                f"attached to it. Bodies they move: {moved}."
            )
        # The carrier's rigid group: up from the carrier while no planned joint is crossed, then down.
        root = carrier
        while not self._planned_body[root]:
            root = int(model.body_parentid[root])
        group = self._subtree(root, stop_at_planned=True)
        return _ResolvedAttachment(
            body=body,
            carrier=carrier,
            qpos_address=int(model.jnt_qposadr[free[0]]),
            geoms=self._subtree(body)[model.geom_bodyid],
            carrier_geoms=group[model.geom_bodyid],
        )

    # ---- checking ------------------------------------------------------------------------------
    def validity_checker(
        self, attachments: Sequence[Attachment] = (), grasp: npt.ArrayLike | None = None
    ) -> UserValidityChecker:
        """A collision and joint-limit checker for one stage (see :class:`UserValidityChecker`)."""
        return UserValidityChecker(self, attachments, grasp)

    def check_limits(self, q: npt.ArrayLike, label: str) -> np.ndarray:
        """q: configuration, shape (d,) -> q as float64, after checking its length, finiteness and limits.

        Raises:
            InvalidOption: One line naming what is wrong (for a limit: the joint, its value and range).
        """
        try:
            q = np.asarray(q, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidOption(f"{label} must be a list of {self.ambient_dim} numbers, got {q!r}.") from None
        if q.shape != (self.ambient_dim,):
            raise InvalidOption(
                f"{label} has shape {q.shape}, but the robot has d={self.ambient_dim} planned joints "
                f"({', '.join(self.joint_names)}): give one value per joint."
            )
        for name, value, low, high in zip(self.joint_names, q, self.lower, self.upper):
            if not np.isfinite(value):
                raise InvalidOption(f"{label}: joint '{name}' = {value}; give a finite value.")
            if not low <= value <= high:
                raise InvalidOption(f"{label}: joint '{name}' = {value:g} is outside its range [{low:g}, {high:g}].")
        return q

    def check_configuration(self, q: npt.ArrayLike, label: str, attachments: Sequence[Attachment] = ()) -> None:
        """Raise unless q is a valid configuration (a start, a goal, a stage's transition point).

        With ``attachments`` q is checked as its own grasp moment (the attached bodies at rest).

        Args:
            q: Configuration, shape (d,).
            label: How the message names q, e.g. ``"start"``.
            attachments: The attachments of the stage q belongs to.

        Raises:
            InvalidOption: One line: wrong length, a joint outside its range, or in collision (the two
                bodies in contact).
        """
        q = self.check_limits(q, label)
        key = tuple(attachments)
        if key not in self._checkers:
            self._checkers[key] = self.validity_checker(key)
        hit = self._checkers[key].find_collision(q)
        if hit is not None:
            first, second, dist = hit
            depth = f"penetration {-dist * 1e3:.1f} mm" if dist < 0 else f"{dist * 1e3:.1f} mm apart, within the margin"
            raise InvalidOption(
                f"{label} is in collision: {first} touches {second} ({depth}). Choose a configuration where they "
                "are apart, or let them touch in the MJCF (contype/conaffinity or <exclude>)."
            )

    # ---- pictures ------------------------------------------------------------------------------
    def render_path(
        self,
        path: npt.ArrayLike,
        out: str | os.PathLike,
        stage_index: npt.ArrayLike | None = None,
        attachments: Sequence[Sequence[Attachment]] = (),
        site: str | None = None,
        n_ghosts: int = 6,
        width: int = 640,
        height: int = 480,
        azimuth: float = 150.0,
        elevation: float = -25.0,
        distance: float | None = None,
        lookat: npt.ArrayLike | None = None,
    ) -> None:
        """Write a PNG of a path: the final pose, translucent poses along the way, a trace.

        Attached bodies move with their carriers; each stage's grasp is its first configuration on
        the path. In the picture an attached body stays where its last carried pose left it (the
        checker of a later stage sees it at rest).

        Args:
            path: Configurations, shape (M, d).
            out: Destination ``.png`` (its folder must exist).
            stage_index: Stage of each configuration, shape (M,); default all 0.
            attachments: The attachments of each stage (one sequence per stage); default none.
            site: Site whose positions draw the trace; default: the origin of the deepest moved body.
            n_ghosts: Translucent intermediate poses.
            width: Image width [px].
            height: Image height [px].
            azimuth: Camera azimuth [deg].
            elevation: Camera elevation [deg].
            distance: Camera distance [m]; default 1.5 times the diagonal of the box around the moved
                bodies along the path (at least 0.8 m).
            lookat: Point the camera looks at, shape (3,) [m]; default the centre of that box.
        """
        path = check_samples(path, ambient_dim=self.ambient_dim, name="path")
        stages = np.zeros(len(path), dtype=int) if stage_index is None else np.asarray(stage_index, dtype=int)
        if stages.shape != (len(path),) or stages.min() < 0 or (attachments and stages.max() >= len(attachments)):
            raise InvalidOption("stage_index must give, for every configuration, a stage with attachments.")
        resolved = [[self._resolve(a) for a in stage] for stage in attachments]
        model, data = self.model, mujoco.MjData(self.model)
        qpos = np.empty((len(path), model.nq))
        current = self.base_qpos.copy()
        relative: list[tuple[_ResolvedAttachment, np.ndarray, np.ndarray]] = []
        robot_positions = np.empty((len(path), len(self.moved_bodies), 3))  # [m], frames the camera should see
        for i, q in enumerate(path):
            current[self.qpos_indices] = q
            data.qpos[:] = current
            mujoco.mj_kinematics(model, data)
            robot_positions[i] = data.xpos[self.moved_bodies]
            if i == 0 or stages[i] != stages[i - 1]:  # a stage begins: its grasp
                relative = [(a, *_relative_pose(data, a)) for a in (resolved[stages[i]] if resolved else ())]
            for attached, position, quaternion in relative:
                _carry(data, attached, position, quaternion)
            current[:] = data.qpos
            qpos[i] = current
        low, high = robot_positions.min(axis=(0, 1)), robot_positions.max(axis=(0, 1))
        if site is None:
            depth = np.zeros(model.nbody, dtype=int)
            for body in range(1, model.nbody):
                depth[body] = depth[model.body_parentid[body]] + 1
            trace = {"trace_body": self.body_name(self.moved_bodies[np.argmax(depth[self.moved_bodies])])}
        else:
            trace = {"site": site}
        # Deferred: the renderer (and the built-in robots it finds sites with), which only pictures
        # need; planning a task file does not wait for it.
        from .rendering import render_path

        render_path(
            [model],
            qpos,
            out,
            n_ghosts=n_ghosts,
            width=width,
            height=height,
            azimuth=azimuth,
            elevation=elevation,
            distance=max(1.5 * np.linalg.norm(high - low), 0.8) if distance is None else distance,
            lookat=(low + high) / 2 if lookat is None else lookat,
            **trace,
        )


def _relative_pose(data: mujoco.MjData, attached: _ResolvedAttachment) -> tuple[np.ndarray, np.ndarray]:
    """The attached body's pose in its carrier's frame, from posed ``data``: (position (3,), quat (4,))."""
    inverse_position, inverse_quaternion = np.empty(3), np.empty(4)
    mujoco.mju_negPose(inverse_position, inverse_quaternion, data.xpos[attached.carrier], data.xquat[attached.carrier])
    position, quaternion = np.empty(3), np.empty(4)
    mujoco.mju_mulPose(
        position,
        quaternion,
        inverse_position,
        inverse_quaternion,
        data.xpos[attached.body],
        data.xquat[attached.body],
    )
    return position, quaternion


def _carry(data: mujoco.MjData, attached: _ResolvedAttachment, position: np.ndarray, quaternion: np.ndarray) -> None:
    """Set the attached body's free-joint qpos so it sits at (position, quaternion) in its carrier's frame."""
    start = attached.qpos_address
    mujoco.mju_mulPose(
        data.qpos[start : start + 3],
        data.qpos[start + 3 : start + 7],
        data.xpos[attached.carrier],
        data.xquat[attached.carrier],
        position,
        quaternion,
    )


class UserValidityChecker(MujocoValidityChecker):
    """Collision and joint-limit test of configurations of a :class:`UserRobot` in one stage.

    The interface is :class:`~problems.validity.MujocoValidityChecker`'s (``is_valid``,
    ``are_valid``, ``__call__`` for OMPL, ``n_checks``, ``lower``, ``upper``, ``ambient_dim``); what
    counts as a collision is described in this module's docstring.

    Args:
        robot: The robot and its scene.
        attachments: Bodies that move with the robot in this stage.
        grasp: The configuration where the stage begins, shape (d,), at which the attached bodies
            are at rest; None: every configuration is its own grasp (the bodies stay at rest).

    Raises:
        UnknownName: An attachment names an unknown body.
        InvalidOption: An attached body without a free joint, a carrier the planned joints do not
            move, a body attached twice, or a grasp of the wrong length or outside the limits.
    """

    def __init__(
        self, robot: UserRobot, attachments: Sequence[Attachment] = (), grasp: npt.ArrayLike | None = None
    ) -> None:
        super().__init__(robot.model, robot.qpos_indices, robot.lower, robot.upper)
        self.robot = robot
        self.attachments = tuple(attachments)
        bodies = [a.body for a in self.attachments]
        if len(set(bodies)) < len(bodies):
            raise InvalidOption(f"A body is attached more than once: {', '.join(bodies)}; attach each body once.")
        self.grasp = None if grasp is None else robot.check_limits(grasp, "grasp")
        model = robot.model
        resolved = [robot._resolve(a) for a in self.attachments]
        moved_geoms = np.isin(model.geom_bodyid, robot.moved_bodies)
        attached_geoms = np.zeros(model.ngeom, dtype=bool)
        self._ignored: set[tuple[int, int]] = set()
        for attached in resolved:
            attached_geoms |= attached.geoms
            for a in np.flatnonzero(attached.geoms).tolist():
                for c in np.flatnonzero(attached.carrier_geoms).tolist():
                    self._ignored.update(((a, c), (c, a)))
        # Per geom: can its contacts be collisions? A list: indexing it per contact beats numpy here.
        self._involved: list[bool] = (moved_geoms | attached_geoms).tolist()
        self.data.qpos[:] = robot.base_qpos
        self._support_limits = self._contacts_at_rest(attached_geoms, moved_geoms)
        self._exempt = bool(self._ignored or self._support_limits)
        self._carried: list[tuple[_ResolvedAttachment, np.ndarray, np.ndarray]] = []
        if self.grasp is not None and resolved:
            at_grasp = mujoco.MjData(model)
            at_grasp.qpos[:] = robot.base_qpos
            at_grasp.qpos[robot.qpos_indices] = self.grasp
            mujoco.mj_kinematics(model, at_grasp)
            self._carried = [(a, *_relative_pose(at_grasp, a)) for a in resolved]

    def _contacts_at_rest(self, attached_geoms: np.ndarray, moved_geoms: np.ndarray) -> dict[tuple[int, int], float]:
        """Smallest allowed ``dist`` [m] of each (attached geom, scene geom) pair in contact at rest."""
        if not attached_geoms.any():
            return {}
        at_rest = mujoco.MjData(self.model)
        at_rest.qpos[:] = self.robot.base_qpos
        mujoco.mj_kinematics(self.model, at_rest)
        mujoco.mj_collision(self.model, at_rest)
        limits: dict[tuple[int, int], float] = {}
        for (g1, g2), dist in zip(at_rest.contact.geom[: at_rest.ncon].tolist(), at_rest.contact.dist.tolist()):
            if (attached_geoms[g1] and not moved_geoms[g2]) or (attached_geoms[g2] and not moved_geoms[g1]):
                limit = min(limits.get((g1, g2), np.inf), dist - SUPPORT_TOLERANCE)
                limits[(g1, g2)] = limits[(g2, g1)] = limit
        return limits

    def _pose(self, q: np.ndarray) -> None:
        """Pose the scene at q (attached bodies carried) and find its contacts."""
        model, data = self.model, self.data
        if self._contiguous:
            data.qpos[: self.ambient_dim] = q
        else:
            data.qpos[self.qpos_indices] = q
        mujoco.mj_kinematics(model, data)
        if self._carried:
            for attached, position, quaternion in self._carried:
                _carry(data, attached, position, quaternion)
            mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)

    def _first_collision(self) -> int:
        """Index of the first contact of the posed scene that is a collision, or -1.

        Plain Python over ``contact.geom.tolist()``: for the few contacts of a check this is faster
        than numpy indexing of such small arrays.
        """
        data = self.data
        if data.ncon == 0:
            return -1
        contact = data.contact
        involved = self._involved
        for i, pair in enumerate(contact.geom.tolist()):
            if not (involved[pair[0]] or involved[pair[1]]):
                continue
            if not self._exempt:
                return i
            pair = tuple(pair)
            if pair in self._ignored:
                continue
            limit = self._support_limits.get(pair)
            if limit is None or contact.dist[i] < limit:
                return i
        return -1

    def is_valid(self, q: np.ndarray) -> bool:
        """q: configuration, shape (d,). True when finite, within limits and free of collisions."""
        self.n_checks += 1
        if not ((q >= self.lower).all() and (q <= self.upper).all()):  # NaN fails too
            return False
        self._pose(q)
        return self._first_collision() < 0

    def are_valid(self, Q: npt.ArrayLike) -> np.ndarray:
        """Q: configurations, shape (N, d) -> (N,) bool."""
        Q = check_samples(Q, ambient_dim=self.ambient_dim, name="configurations")
        self.n_checks += len(Q)
        valid = np.all((Q >= self.lower) & (Q <= self.upper), axis=1)
        for row in np.flatnonzero(valid):
            self._pose(Q[row])
            valid[row] = self._first_collision() < 0
        return valid

    def find_collision(self, q: npt.ArrayLike) -> tuple[str, str, float] | None:
        """The first collision at q, or None: (first body, second body, ``dist`` [m], negative = penetration).

        The bodies are named as ``"body 'link3' (geom 'link3_geom')"``; limits are not checked.
        """
        self._pose(np.asarray(q, dtype=np.float64))
        i = self._first_collision()
        if i < 0:
            return None
        g1, g2 = self.data.contact.geom[i].tolist()
        return self._describe(g1), self._describe(g2), float(self.data.contact.dist[i])

    def _describe(self, geom: int) -> str:
        body = f"body '{self.robot.body_name(int(self.model.geom_bodyid[geom]))}'"
        name = self.model.geom(geom).name
        return f"{body} (geom '{name}')" if name else body
