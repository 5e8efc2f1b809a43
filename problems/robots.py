"""The MuJoCo robots of this project: loading their scenes, and batched forward kinematics of sites.

Three hand-written MJCF robots live in ``problems/assets`` (primitives only, no meshes):

- ``arm3``: base yaw + 2 pitch joints, site ``ee`` at the tip (d = 3);
- ``arm6``: base yaw, shoulder and elbow pitch, roll-pitch-roll wrist, a two-finger hand with site
  ``ee`` between the fingers whose z-axis is the axis of a grasped cup (d = 6);
- ``handover``: the ``arm6`` arm plus a separate mobile robot on two slide joints (world x and y)
  carrying a tray with the site ``tray`` (d = 8: six arm joints, then base x, y).

A configuration q of d coordinates is ``qpos[:d]`` (every joint of these models is a hinge or a
slide, so ``nq = nv = d``). :class:`Kinematics` evaluates site poses and their Jacobians for one q
(a tight ``mj_kinematics``/``mj_comPos``/``mj_jacSite`` path, for OMPL callbacks) or for many
(``mujoco.batch`` with contacts disabled, for dataset generation and ground-truth evaluation).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import mujoco.batch
import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import InvalidOption, unknown_name_error
from learned_constraints.validation import check_samples

ASSETS = Path(__file__).resolve().parent / "assets"


@dataclass(frozen=True)
class RobotInfo:
    """What the rest of the project needs to know about one robot.

    Attributes:
        name: Folder under ``problems/assets``.
        ambient_dim: d, the number of joints.
        scenes: Scene files (without ``.xml``) in the folder; the first is the dataset scene.
        joint_names: The d joints in q order.
        home: A collision-free configuration in every scene of the robot, shape (d,).
    """

    name: str
    ambient_dim: int
    scenes: tuple[str, ...]
    joint_names: tuple[str, ...]
    home: tuple[float, ...]


ROBOTS: dict[str, RobotInfo] = {
    "arm3": RobotInfo("arm3", 3, ("scene", "arm_plane"), ("j1", "j2", "j3"), (0.0, 0.0, 0.0)),
    "arm6": RobotInfo(
        "arm6", 6, ("scene", "cup_carry"), ("j1", "j2", "j3", "j4", "j5", "j6"), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ),
    "handover": RobotInfo(
        "handover",
        8,
        ("scene", "handover"),
        ("j1", "j2", "j3", "j4", "j5", "j6", "base_x", "base_y"),
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.75, 0.55),
    ),
}


def robot_info(robot: str) -> RobotInfo:
    """The :class:`RobotInfo` of ``robot``.

    Raises:
        UnknownName: No such robot; the message lists them.
    """
    if robot not in ROBOTS:
        raise unknown_name_error("robot", robot, ROBOTS)
    return ROBOTS[robot]


def scene_path(robot: str, scene: str = "scene") -> Path:
    """Path of ``problems/assets/<robot>/<scene>.xml``.

    Raises:
        UnknownName: Unknown robot or scene.
    """
    info = robot_info(robot)
    if scene not in info.scenes:
        raise unknown_name_error(f"scene of robot '{robot}'", scene, info.scenes)
    return ASSETS / info.name / f"{scene}.xml"


def load_spec(robot: str, scene: str = "scene") -> mujoco.MjSpec:
    """The editable MJCF of a scene (add an attached object, then ``compile()``)."""
    return mujoco.MjSpec.from_file(str(scene_path(robot, scene)))


def load_model(robot: str, scene: str = "scene") -> mujoco.MjModel:
    """The compiled scene ``problems/assets/<robot>/<scene>.xml``."""
    return mujoco.MjModel.from_xml_path(str(scene_path(robot, scene)))


def joint_limits(model: mujoco.MjModel, ambient_dim: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits of the first d joints, each shape (d,)."""
    d = model.njnt if ambient_dim is None else ambient_dim
    return model.jnt_range[:d, 0].copy(), model.jnt_range[:d, 1].copy()


def site_id(model: mujoco.MjModel, name: str) -> int:
    """Index of the site called ``name``.

    Raises:
        UnknownName: No such site; the message lists the model's sites.
    """
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if index < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)]
        raise unknown_name_error("site", name, names)
    return int(index)


@dataclass
class SiteKinematics:
    """Poses (and optionally Jacobians) of S sites at N configurations.

    Attributes:
        positions: Site origins in the world, shape (N, S, 3) [m].
        rotations: Site frames (columns = site axes in world coordinates), shape (N, S, 3, 3).
        jacp: d(position)/dq, shape (N, S, 3, d), or None.
        jacr: Angular-velocity Jacobian, shape (N, S, 3, d), or None; column i is the rotation
            axis of joint i, so d(axis a of the site)/dq_i = jacr[..., i] x a.
    """

    positions: np.ndarray
    rotations: np.ndarray
    jacp: np.ndarray | None = None
    jacr: np.ndarray | None = None


class Kinematics:
    """Forward kinematics and site Jacobians of a MuJoCo model, for one q or for many.

    Contacts are disabled in an internal copy of the model, so the model given is left unchanged.

    Args:
        model: A compiled scene whose first d joints are the robot's.
        sites: Names of the sites to evaluate, in the order of the S axis of the results.
        ambient_dim: d; default: ``model.nq``.
        chunk: Number of configurations per ``mujoco.batch`` call.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        sites: Sequence[str] = ("ee",),
        ambient_dim: int | None = None,
        chunk: int = 4096,
    ) -> None:
        self.ambient_dim = int(model.nq if ambient_dim is None else ambient_dim)
        if model.nq != model.nv or not 0 < self.ambient_dim <= model.nq:
            raise InvalidOption(
                f"Kinematics needs hinge/slide joints only (nq == nv) and 0 < d <= nq; got nq={model.nq}, "
                f"nv={model.nv}, d={self.ambient_dim}."
            )
        if chunk < 1:
            raise InvalidOption(f"chunk must be >= 1, got {chunk}.")
        self.model = copy.deepcopy(model)
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.site_names = tuple(sites)
        self.site_ids = np.array([site_id(self.model, name) for name in self.site_names], dtype=np.int64)
        self.site_bodies = self.model.site_bodyid[self.site_ids].copy()
        self.chunk = int(chunk)
        self._data = mujoco.MjData(self.model)
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._batch: mujoco.batch.Batch | None = None

    # ---- one configuration (OMPL callbacks) -------------------------------------------------
    def pose(self, q: np.ndarray, site: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """q: shape (d,) -> (position (3,), rotation (3, 3)) of site number ``site``."""
        data = self._data
        data.qpos[: self.ambient_dim] = q
        mujoco.mj_kinematics(self.model, data)
        index = self.site_ids[site]
        return data.site_xpos[index].copy(), data.site_xmat[index].reshape(3, 3).copy()

    def pose_and_jacobian(self, q: np.ndarray, site: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q: shape (d,) -> (position (3,), rotation (3, 3), jacp (3, d), jacr (3, d))."""
        data = self._data
        data.qpos[: self.ambient_dim] = q
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)  # mj_jacSite reads cdof and subtree_com
        index = self.site_ids[site]
        mujoco.mj_jacSite(self.model, data, self._jacp, self._jacr, int(index))
        d = self.ambient_dim
        return (
            data.site_xpos[index].copy(),
            data.site_xmat[index].reshape(3, 3).copy(),
            self._jacp[:, :d].copy(),
            self._jacr[:, :d].copy(),
        )

    # ---- many configurations ----------------------------------------------------------------
    def evaluate(self, Q: npt.ArrayLike, jacobians: bool = True) -> SiteKinematics:
        """Site poses (and Jacobians) at every row of Q.

        Args:
            Q: Configurations, shape (N, d).
            jacobians: Also compute ``jacp`` and ``jacr``.

        Returns:
            A :class:`SiteKinematics` with arrays of leading size N.
        """
        Q = check_samples(Q, ambient_dim=self.ambient_dim, name="configurations")
        n, n_sites, d = len(Q), len(self.site_ids), self.ambient_dim
        positions = np.empty((n, n_sites, 3))
        rotations = np.empty((n, n_sites, 3, 3))
        jacp = np.empty((n, n_sites, 3, d)) if jacobians else None
        jacr = np.empty((n, n_sites, 3, d)) if jacobians else None
        if n <= 8:  # the batch's fixed cost is not worth it
            for row, q in enumerate(Q):
                for s in range(n_sites):
                    if jacobians:
                        positions[row, s], rotations[row, s], jacp[row, s], jacr[row, s] = self.pose_and_jacobian(q, s)
                    else:
                        positions[row, s], rotations[row, s] = self.pose(q, s)
            return SiteKinematics(positions, rotations, jacp, jacr)
        batch, qpos, site_xpos, site_xmat = self._get_batch()
        for start in range(0, n, self.chunk):
            stop = min(start + self.chunk, n)
            ids = np.arange(stop - start)
            qpos[ids, :d] = Q[start:stop]
            batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_POS)
            positions[start:stop] = site_xpos[ids][:, self.site_ids]
            rotations[start:stop] = site_xmat[ids][:, self.site_ids].reshape(-1, n_sites, 3, 3)
            if jacobians:
                for s, body in enumerate(self.site_bodies):
                    point_jacobian, rotation_jacobian = batch.jac(
                        np.full(ids.size, body), positions[start:stop, s], ids
                    )
                    jacp[start:stop, s] = point_jacobian[:, :, :d]
                    jacr[start:stop, s] = rotation_jacobian[:, :, :d]
        return SiteKinematics(positions, rotations, jacp, jacr)

    def _get_batch(self):
        if self._batch is None:
            self._batch = mujoco.batch.Batch(self.model, self.chunk, nthread=1)
            # Bind every output before the first call (an output bound later reads 0 until the next call).
            self._bound = (self._batch.bind("qpos"), self._batch.bind("site_xpos"), self._batch.bind("site_xmat"))
        return (self._batch, *self._bound)


def skew(vectors: np.ndarray) -> np.ndarray:
    """Cross-product matrices: v (..., 3) -> [v]x (..., 3, 3), so [v]x w = v x w."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], axis=-2)


def axis_jacobian(axis: np.ndarray, jacr: np.ndarray) -> np.ndarray:
    """d(axis)/dq of a unit vector fixed in a moving frame.

    Args:
        axis: The vector in world coordinates, shape (..., 3).
        jacr: The frame's angular Jacobian, shape (..., 3, d).

    Returns:
        Shape (..., 3, d): column i is ``jacr[:, i] x axis`` = ``-[axis]x jacr[:, i]``.
    """
    return -skew(axis) @ jacr
