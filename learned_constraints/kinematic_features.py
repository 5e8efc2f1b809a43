"""Kinematic features: the world poses of MuJoCo sites as functions of the planned joints.

For sites s_1, ..., s_S and planned joints q (d,), phi(q) lists, site by site, the position p_s (3)
[m] and then the rotation matrix R_s flattened row-major (9), so phi has n = 12 S entries.

The forward kinematics is read once from a compiled ``mujoco.MjModel`` into plain arrays
(:data:`ARRAY_SHAPES`): per site, a world pose (R, p) (the frame in which the site's first joint
acts, at the base configuration) and a chain of steps applied to it left to right:

- ``FIXED`` (R_step, p_step): p <- p + R p_step, R <- R R_step;
- ``HINGE`` (a, k, q0): R <- R Rot(a, q[k] - q0), about the unit axis a of the current frame;
- ``SLIDE`` (a, k, q0): p <- p + R a (q[k] - q0).

Joints on a site's path that are not planned are folded into ``FIXED`` steps at their value in the
base configuration (a keyframe, else ``qpos0``). numpy, torch (differentiable, any float dtype) and
a numba kernel for one point (:mod:`learned_constraints.compiled_kinematics`) evaluate the same
arrays; a checkpoint stores them, so loading needs neither the MJCF file nor any code.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from .exceptions import InvalidData, InvalidOption, unknown_name_error
from .validation import check_samples

if TYPE_CHECKING:
    import torch

FIXED, HINGE, SLIDE = 0, 1, 2
"""Step kinds of a chain."""

CHECKPOINT_KIND = "kinematic_features"
CHECKPOINT_VERSION = 1

ARRAY_SHAPES = {
    "step_kind": ("S",),
    "step_rotation": ("S", 3, 3),
    "step_translation": ("S", 3),
    "step_axis": ("S", 3),
    "step_joint": ("S",),
    "step_offset": ("S",),
    "site_step_start": ("sites+1",),
    "base_rotation": ("sites", 3, 3),
    "base_position": ("sites", 3),
}
"""The chain arrays and their shapes; steps ``site_step_start[s]:site_step_start[s + 1]`` are site s's.

``FIXED`` steps use ``step_rotation`` and ``step_translation`` [m]; ``HINGE`` and ``SLIDE`` steps use
``step_axis``, ``step_joint`` (the index k into q) and ``step_offset`` (q0) [rad or m].
"""

_INTEGER_ARRAYS = ("step_kind", "step_joint", "site_step_start")


class Step(NamedTuple):
    """One step of a chain, a row of the ``step_*`` arrays."""

    kind: int
    rotation: np.ndarray = np.eye(3)
    translation: np.ndarray = np.zeros(3)
    axis: np.ndarray = np.zeros(3)
    joint: int = -1
    offset: float = 0.0

    def followed_by(self, other: Step) -> Step:
        """The ``FIXED`` step equal to this ``FIXED`` step and then ``other``, also ``FIXED``."""
        return Step(FIXED, self.rotation @ other.rotation, self.translation + self.rotation @ other.translation)


class KinematicFeatures:
    """The map q (d,) -> phi(q) (n,) of site poses, and its Jacobian dphi/dq (n, d).

    Build it with :meth:`from_model`, :meth:`from_mjcf` or :meth:`from_checkpoint`.

    Args:
        arrays: The chains, see :data:`ARRAY_SHAPES` (checked, then copied).
        joint_names: The d planned joints, in q order.
        site_names: The sites, in feature order.
        mjcf: The model file the chains were read from, or None.
        keyframe: The keyframe of the base configuration, or None for ``qpos0``.

    Raises:
        InvalidData: Arrays inconsistent with each other or with the names; the message says how.
    """

    def __init__(
        self,
        arrays: Mapping[str, np.ndarray],
        joint_names: Sequence[str],
        site_names: Sequence[str],
        mjcf: str | None = None,
        keyframe: int | str | None = None,
    ):
        self.joint_names = tuple(joint_names)
        self.site_names = tuple(site_names)
        self.ambient_dim = len(self.joint_names)
        self.n_features = 12 * len(self.site_names)
        self.mjcf = mjcf
        self.keyframe = keyframe
        self._arrays = _checked_arrays(arrays, self.ambient_dim, len(self.site_names))
        self._constants = {name: value for name, value in self._arrays.items() if name not in _INTEGER_ARRAYS}
        self._constants["step_skew"] = np.cross(self._arrays["step_axis"][:, None, :], -np.eye(3))  # a x v
        self._constants["identity"] = np.eye(3)

    @classmethod
    def from_model(
        cls,
        model: mujoco.MjModel,
        joints: Sequence[str],
        sites: Sequence[str],
        keyframe: int | str | None = None,
        mjcf: str | None = None,
    ) -> KinematicFeatures:
        """Read the chains of ``sites`` with respect to the planned ``joints`` from a compiled model.

        Raises:
            UnknownName: An unknown joint, site or keyframe; the message lists the valid ones.
            InvalidOption: No joints or sites, a name given twice, a planned joint that is not a
                hinge or a slide, a free joint inside a chain, a site that depends on no planned joint.
        """
        joint_ids = _ids(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt, "joint", joints)
        site_ids = _ids(model, mujoco.mjtObj.mjOBJ_SITE, model.nsite, "site", sites)
        for name, joint in zip(joints, joint_ids):
            kind = mujoco.mjtJoint(int(model.jnt_type[joint]))
            if kind not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
                message = f"Planned joint '{name}' is a {kind.name} joint; only hinge and slide joints can be planned."
                raise InvalidOption(message)
        data = mujoco.MjData(model)
        if keyframe is None:
            mujoco.mj_resetData(model, data)
        else:
            mujoco.mj_resetDataKeyframe(model, data, _keyframe_id(model, keyframe))
        mujoco.mj_kinematics(model, data)
        planned = {joint: index for index, joint in enumerate(joint_ids)}
        chains = [_site_chain(model, data, site, name, planned) for site, name in zip(site_ids, sites)]
        steps = [step for chain in chains for step in chain[1:]]
        arrays = {f"step_{field}": np.array([getattr(step, field) for step in steps]) for field in Step._fields}
        arrays["site_step_start"] = np.cumsum([0] + [len(chain) - 1 for chain in chains])
        arrays["base_rotation"] = np.array([chain[0].rotation for chain in chains])
        arrays["base_position"] = np.array([chain[0].translation for chain in chains])
        return cls(arrays, joints, sites, mjcf=mjcf, keyframe=keyframe)

    @classmethod
    def from_mjcf(
        cls, path: str | Path, joints: Sequence[str], sites: Sequence[str], keyframe: int | str | None = None
    ) -> KinematicFeatures:
        """Compile the MJCF file ``path`` with MuJoCo and read its chains, see :meth:`from_model`.

        Raises:
            InvalidOption: The file does not exist.
            InvalidData: MuJoCo cannot compile the file; the message is MuJoCo's, on one line.
        """
        if not Path(path).is_file():
            raise InvalidOption(f"Robot model '{path}' does not exist. Pass the path of an MJCF file.")
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as error:
            raise InvalidData(f"MuJoCo cannot compile '{path}': {' '.join(str(error).split())}") from None
        return cls.from_model(model, joints, sites, keyframe=keyframe, mjcf=str(path))

    def value_and_jacobian(self, Q: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """phi and dphi/dq at N configurations.

        Args:
            Q: Configurations, shape (N, d).

        Returns:
            Features, shape (N, n), and their Jacobians, shape (N, n, d), float64.

        Raises:
            InvalidData, DimensionMismatch: See :func:`~learned_constraints.validation.check_samples`.
        """
        Q = check_samples(Q, ambient_dim=self.ambient_dim, name="Q")
        return _evaluate_batched(Q, self._constants, self._arrays, np, np.zeros)

    def torch_value_and_jacobian(self, Q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """phi and dphi/dq at N configurations; autograd flows through both to ``Q``.

        Args:
            Q: Configurations, shape (N, d), any floating dtype.

        Returns:
            Features, shape (N, n), and their Jacobians, shape (N, n, d), with the dtype and device of ``Q``.

        Raises:
            InvalidData, DimensionMismatch: ``Q`` is not a floating tensor, has the wrong shape, NaN or inf.
        """
        import torch  # here: the analytic robot constraints use these chains without torch

        if not (isinstance(Q, torch.Tensor) and Q.is_floating_point()):
            raise InvalidData(f"Q must be a floating-point torch.Tensor of shape (N, {self.ambient_dim}).")
        check_samples(Q.detach().to("cpu", torch.float64), ambient_dim=self.ambient_dim, name="Q")
        constants = {name: torch.as_tensor(value).to(Q) for name, value in self._constants.items()}
        return _evaluate_batched(Q, constants, self._arrays, torch, Q.new_zeros)

    def chain_arrays(self) -> dict[str, np.ndarray]:
        """The chains, as :data:`ARRAY_SHAPES` lists them (in its order): the arguments of
        :func:`~learned_constraints.compiled_kinematics.evaluate_point`."""
        return {name: self._arrays[name].copy() for name in ARRAY_SHAPES}

    def to_checkpoint(self) -> tuple[dict, dict[str, np.ndarray]]:
        """JSON-able metadata and the arrays of :data:`ARRAY_SHAPES`, as :meth:`from_checkpoint` reads them."""
        meta = {"kind": CHECKPOINT_KIND, "version": CHECKPOINT_VERSION, "mjcf": self.mjcf, "keyframe": self.keyframe}
        meta |= {"joint_names": list(self.joint_names), "site_names": list(self.site_names)}
        return meta, {name: value.copy() for name, value in self._arrays.items()}

    @classmethod
    def from_checkpoint(cls, meta: Mapping, arrays: Mapping[str, np.ndarray]) -> KinematicFeatures:
        """Rebuild the features from the output of :meth:`to_checkpoint`, without the model file.

        Raises:
            InvalidData: Missing or malformed metadata or arrays; the message says which and how.
        """
        _require(
            isinstance(meta, Mapping) and meta.get("kind") == CHECKPOINT_KIND, f"its kind is not {CHECKPOINT_KIND!r}"
        )
        _require(
            meta.get("version") == CHECKPOINT_VERSION, f"version {meta.get('version')!r}, expected {CHECKPOINT_VERSION}"
        )
        for key in ("joint_names", "site_names"):
            names = meta.get(key)
            strings = isinstance(names, list) and len(names) > 0 and all(isinstance(name, str) for name in names)
            _require(strings, f"'{key}' must be a non-empty list of strings, got {names!r}")
            _require(len(set(names)) == len(names), f"'{key}' names an entry twice: {names}")
        _require(isinstance(meta.get("keyframe"), int | str | None), "'keyframe' must be an int, a string or None")
        _require(isinstance(meta.get("mjcf"), str | None), "'mjcf' must be a string or None")
        return cls(
            arrays, meta["joint_names"], meta["site_names"], mjcf=meta.get("mjcf"), keyframe=meta.get("keyframe")
        )


def _require(condition: bool, problem: str) -> None:
    """Raise InvalidData saying what is wrong with stored kinematic features unless ``condition`` holds."""
    if not condition:
        raise InvalidData(f"Corrupt kinematic features: {problem}.")


def _ids(model: mujoco.MjModel, object_type: mujoco.mjtObj, count: int, kind: str, names: Sequence[str]) -> list[int]:
    """MuJoCo ids of ``names``; raises on an empty list, a name given twice or an unknown name."""
    if len(names) == 0:
        raise InvalidOption(f"No {kind}s given; name at least one.")
    available = [mujoco.mj_id2name(model, object_type, i) or f"#{i}" for i in range(count)]
    ids = [mujoco.mj_name2id(model, object_type, name) for name in names]
    for name, index in zip(names, ids):
        if index < 0:
            raise unknown_name_error(kind, name, available)
        if ids.count(index) > 1:
            raise InvalidOption(f"{kind.capitalize()} '{name}' is given twice; name each {kind} once.")
    return ids


def _keyframe_id(model: mujoco.MjModel, keyframe: int | str) -> int:
    """Index of a keyframe given by name or index; raises listing the available keyframes."""
    if model.nkey == 0:
        raise InvalidOption(f"The model has no keyframes, so keyframe {keyframe!r} does not exist; use keyframe=None.")
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe) if isinstance(keyframe, str) else keyframe
    if not 0 <= index < model.nkey:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_KEY, i) or "unnamed" for i in range(model.nkey)]
        raise unknown_name_error("keyframe", str(keyframe), [f"{i} ({name})" for i, name in enumerate(names)])
    return int(index)


def _rotation(quaternion: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (w, x, y, z), normalised first."""
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, quaternion / np.linalg.norm(quaternion))
    return matrix.reshape(3, 3)


def _site_chain(model: mujoco.MjModel, data: mujoco.MjData, site: int, name: str, planned: dict[int, int]) -> list:
    """The steps of one site, led by its base pose as a ``FIXED`` step, with runs of ``FIXED`` steps merged.

    ``data`` holds the base configuration after ``mj_kinematics``; ``planned`` maps joint ids to indices into q.
    """
    path = [int(model.site_bodyid[site])]
    while path[0] != 0:
        path.insert(0, int(model.body_parentid[path[0]]))
    joints = {body: range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body]) for body in path}
    top = next((i for i, body in enumerate(path) if any(joint in planned for joint in joints[body])), None)
    if top is None:
        raise InvalidOption(f"Site '{name}' does not depend on any planned joint; plan a joint above it or drop it.")
    steps = [Step(FIXED, data.xmat[path[top - 1]].reshape(3, 3).copy(), data.xpos[path[top - 1]].copy())]
    for body in path[top:]:
        steps.append(Step(FIXED, _rotation(model.body_quat[body]), model.body_pos[body].copy()))
        for joint in joints[body]:
            steps += _joint_steps(model, data, joint, planned, name)
    steps.append(Step(FIXED, _rotation(model.site_quat[site]), model.site_pos[site].copy()))
    merged = steps[:1]
    for step in steps[1:]:
        both_fixed = step.kind == FIXED and merged[-1].kind == FIXED
        merged[-1:] = [merged[-1].followed_by(step)] if both_fixed else [merged[-1], step]
    return merged


def _joint_steps(model: mujoco.MjModel, data: mujoco.MjData, joint: int, planned: dict[int, int], site: str) -> list:
    """The steps of one joint on the path of ``site``; a joint that is not planned is fixed at its base value."""
    kind, anchor, axis = model.jnt_type[joint], model.jnt_pos[joint].copy(), model.jnt_axis[joint].copy()
    address = model.jnt_qposadr[joint]
    q0, value = model.qpos0[address], data.qpos[address] - model.qpos0[address]
    if kind == mujoco.mjtJoint.mjJNT_FREE:
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        raise InvalidOption(f"Free joint '{name}' lies between a planned joint and site '{site}'.")
    if kind == mujoco.mjtJoint.mjJNT_SLIDE:
        return [
            Step(SLIDE, axis=axis, joint=planned[joint], offset=q0)
            if joint in planned
            else Step(FIXED, translation=axis * value)
        ]
    if joint in planned:
        rotating = Step(HINGE, axis=axis, joint=planned[joint], offset=q0)
    elif kind == mujoco.mjtJoint.mjJNT_HINGE:
        quaternion = np.empty(4)
        mujoco.mju_axisAngle2Quat(quaternion, axis, value)
        rotating = Step(FIXED, _rotation(quaternion))
    else:
        rotating = Step(FIXED, _rotation(data.qpos[address : address + 4]))
    return [Step(FIXED, translation=anchor), rotating, Step(FIXED, translation=-anchor)]  # about the anchor jnt_pos


def _checked_arrays(arrays: Mapping[str, np.ndarray], ambient_dim: int, n_sites: int) -> dict[str, np.ndarray]:
    """C-contiguous float64 or int64 copies of the chain arrays; raises InvalidData on the first inconsistency."""
    _require(set(ARRAY_SHAPES) <= set(arrays), f"arrays {sorted(set(ARRAY_SHAPES) - set(arrays))} are missing")
    sizes = {"S": np.size(arrays["step_kind"]), "sites": n_sites, "sites+1": n_sites + 1}
    checked = {}
    for name, shape in ARRAY_SHAPES.items():
        value, expected = np.asarray(arrays[name]), tuple(sizes.get(size, size) for size in shape)
        problem = f"'{name}' must be real and finite with shape {expected}; got shape {value.shape}, {value.dtype}"
        _require(value.shape == expected and value.dtype.kind in "iuf" and np.isfinite(value).all(), problem)
        integer = name in _INTEGER_ARRAYS
        _require(not integer or np.array_equal(value, np.round(value)), f"'{name}' must hold integers")
        checked[name] = np.array(value, dtype=np.int64 if integer else np.float64, order="C")
    kind, joint, start = checked["step_kind"], checked["step_joint"], checked["site_step_start"]
    moving = kind != FIXED
    _require(np.isin(kind, (FIXED, HINGE, SLIDE)).all(), f"'step_kind' must be {FIXED}, {HINGE} or {SLIDE}")
    _require(((joint >= 0) & (joint < ambient_dim))[moving].all(), f"'step_joint' is outside [0, {ambient_dim})")
    unit = np.allclose(np.linalg.norm(checked["step_axis"][moving], axis=1), 1.0, atol=1e-9)
    _require(unit, "'step_axis' of a hinge or slide is not a unit vector")
    for name in ("step_rotation", "base_rotation"):
        rotations = checked[name]
        orthonormal = np.allclose(rotations @ rotations.swapaxes(1, 2), np.eye(3), atol=1e-9)
        _require(orthonormal and (np.linalg.det(rotations) > 0).all(), f"'{name}' holds a non-rotation")
    rising = start[0] == 0 and start[-1] == kind.size and (np.diff(start) >= 0).all()
    _require(rising, f"'site_step_start' must rise from 0 to the number of steps, {kind.size}")
    for site in range(n_sites):
        _require(moving[start[site] : start[site + 1]].any(), f"site {site} has no hinge or slide step")
    return checked


def _cross(a, b, xp):
    """a x b over the last axis, broadcast, with numpy or torch (``xp``)."""
    x, y = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    return xp.stack([x, y, a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], -1)


def _evaluate_batched(Q, constants: Mapping, arrays: Mapping[str, np.ndarray], xp, zeros: Callable):
    """phi (N, n) and dphi/dq (N, n, d) at Q (N, d), with numpy or torch (``xp``).

    ``constants`` holds the chains' float arrays (with ``step_skew`` and ``identity``) as ``xp``
    arrays of Q's dtype; ``arrays`` holds the numpy chain arrays, for the integer ones.
    """
    n_samples, ambient_dim = Q.shape
    start = arrays["site_step_start"]
    features, jacobian = (
        zeros((n_samples, 12 * (len(start) - 1))),
        zeros((n_samples, 12 * (len(start) - 1), ambient_dim)),
    )
    for site in range(len(start) - 1):
        rotation, position = constants["base_rotation"][site], constants["base_position"][site]
        hinges, row = [], 12 * site
        for step in range(start[site], start[site + 1]):
            kind, joint = arrays["step_kind"][step], int(arrays["step_joint"][step])
            if kind == FIXED:
                position = position + rotation @ constants["step_translation"][step]
                rotation = rotation @ constants["step_rotation"][step]
                continue
            angle = Q[:, joint] - arrays["step_offset"][step]
            world_axis = rotation @ constants["step_axis"][step]
            if kind == SLIDE:
                position = position + world_axis * angle[:, None]
                jacobian[:, row : row + 3, joint] += world_axis
                continue
            hinges.append((joint, world_axis, position))
            skew, cos, sin = constants["step_skew"][step], xp.cos(angle)[:, None, None], xp.sin(angle)[:, None, None]
            rotation = rotation @ (constants["identity"] + sin * skew + (1 - cos) * (skew @ skew))
        features[:, row : row + 3] = position
        features[:, row + 3 : row + 12] = rotation.reshape(-1, 9)
        for joint, world_axis, origin in hinges:  # dp/dq = w x (p - o), dR/dq = skew(w) R
            jacobian[:, row : row + 3, joint] += _cross(world_axis, position - origin, xp)
            rotation_rate = _cross(world_axis[..., None, :], rotation.swapaxes(-1, -2), xp).swapaxes(-1, -2)
            jacobian[:, row + 3 : row + 12, joint] += rotation_rate.reshape(-1, 9)
    return features, jacobian
