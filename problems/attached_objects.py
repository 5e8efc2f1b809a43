"""Objects that move with a robot between stages: one compiled scene per stage.

A grasped cup changes the free space: before the grasp it is an obstacle in the world, while it is
carried it moves with the hand (and must itself avoid the obstacles), after the place it is an
obstacle again at its new position. :func:`scene_with_object` builds each of these variants from a
scene's MJCF, so every stage of a problem gets its own ``MjModel`` and validity checker.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import InvalidOption

_GEOM_TYPES = {"cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "box": mujoco.mjtGeom.mjGEOM_BOX}


@dataclass(frozen=True)
class ObjectShape:
    """A rigid object made of one primitive.

    Attributes:
        name: Body name of the object in the compiled scene.
        geom_type: ``"cylinder"`` (size: radius, half-height) or ``"box"`` (size: three half-sizes).
        size: MuJoCo geom size [m].
        rgba: Colour.
    """

    name: str
    geom_type: str
    size: tuple[float, ...]
    rgba: tuple[float, float, float, float] = (0.85, 0.15, 0.15, 1.0)

    def __post_init__(self) -> None:
        if self.geom_type not in _GEOM_TYPES:
            raise InvalidOption(f"geom_type must be one of {sorted(_GEOM_TYPES)}, got '{self.geom_type}'.")


def scene_with_object(
    spec: mujoco.MjSpec,
    shape: ObjectShape,
    parent: str | None,
    pos: npt.ArrayLike,
    quat: npt.ArrayLike = (1.0, 0.0, 0.0, 0.0),
    free_of: Sequence[str] = (),
) -> mujoco.MjModel:
    """Compile ``spec`` with the object added (``spec`` is not modified).

    Args:
        spec: The scene's MJCF (e.g. :func:`problems.robots.load_spec`).
        shape: The object.
        parent: Body it is rigidly attached to (it then collides like a robot link: with obstacles
            and with the robot's other links), or None to place it in the world as an obstacle.
        pos: Position in the parent's frame (the world's if ``parent`` is None), shape (3,) [m].
        quat: Orientation in that frame, (w, x, y, z).
        free_of: Bodies the object may touch (the hand around a cup, the tray under it).

    Returns:
        The compiled model.
    """
    spec = spec.copy()
    holder = spec.worldbody if parent is None else spec.body(parent)
    if holder is None:
        raise InvalidOption(f"The scene has no body '{parent}' to attach '{shape.name}' to.")
    body = holder.add_body(name=shape.name, pos=np.asarray(pos, dtype=float), quat=np.asarray(quat, dtype=float))
    size = list(shape.size) + [0.0] * (3 - len(shape.size))
    # Robot scheme when carried (meets obstacles and links), obstacle scheme when left in the world.
    contype, conaffinity = (1, 2) if parent is None else (2, 3)
    body.add_geom(
        name=f"{shape.name}_g",
        type=_GEOM_TYPES[shape.geom_type],
        size=size,
        rgba=list(shape.rgba),
        contype=contype,
        conaffinity=conaffinity,
    )
    for other in free_of:
        spec.add_exclude(bodyname1=shape.name, bodyname2=other)
    return spec.compile()
