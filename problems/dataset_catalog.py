"""The catalogue of this project's datasets: names, sizes, dimensions and constraints in words.

Kept apart from their generators (:mod:`.datasets`, which needs MuJoCo and numba) so that the
command line lists the names without importing them.
"""

from __future__ import annotations

from dataclasses import dataclass

from learned_constraints.exceptions import unknown_name_error

PLANE_OFFSET = 0.3  # [m], the Plane dataset's z = c
TILT_TOLERANCE = 0.1  # largest ||upright residual||, a tilt of 5.72 degrees
NAV_CENTER = (0.0, 0.0)
NAV_RADIUS = 1.0


@dataclass(frozen=True)
class DatasetInfo:
    """One dataset: its size in the paper, dimensions, kind and the constraint in words.

    ``robot`` names the robot whose joints the points hold (``None``: plain coordinates), and
    ``sites`` the sites of that robot that carry what the task is about (the tool, the tray): a
    model learned from the dataset sees their poses (:func:`problems.datasets.site_features`).
    """

    name: str
    default_n: int
    ambient_dim: int
    codim: int
    kind: str
    constraint: str
    robot: str | None = None
    sites: tuple[str, ...] = ()


DATASETS: dict[str, DatasetInfo] = {
    info.name: info
    for info in (
        DatasetInfo(
            "nav",
            15000,
            2,
            1,
            "inequality",
            f"2-D point q with ||q - {list(NAV_CENTER)}|| <= {NAV_RADIUS}; "
            "uniform in that disc (rejection sampling from its bounding square).",
        ),
        DatasetInfo(
            "sphere",
            10000,
            3,
            1,
            "equality",
            "3-D point on the unit sphere ||q|| = 1, uniform (Gaussian samples projected radially).",
        ),
        DatasetInfo("circle", 1000, 3, 2, "equality", "3-D point on the unit circle x^2 + y^2 = 1, z = 0, uniform."),
        DatasetInfo(
            "plane",
            999,
            3,
            1,
            "equality",
            f"3-DOF arm (arm3: yaw, pitch, pitch): site 'ee' on the plane "
            f"z = {PLANE_OFFSET} m; h = p_z - {PLANE_OFFSET}.",
            "arm3",
            ("ee",),
        ),
        DatasetInfo(
            "orient",
            21153,
            6,
            2,
            "equality",
            "6-DOF arm (arm6): z-axis of site 'ee' (the axis of a "
            "grasped cup) straight up; h = 2 (z_x, z_y) / (1 + z_z).",
            "arm6",
            ("ee",),
        ),
        DatasetInfo(
            "tilt",
            2000,
            6,
            1,
            "inequality",
            f"6-DOF arm (arm6): z-axis of site 'ee' tilted from vertical by "
            f"at most 2 atan({TILT_TOLERANCE}/2) = 5.72 deg, i.e. ||2 (z_x, z_y) / (1 + z_z)|| <= "
            f"{TILT_TOLERANCE}; targets uniform in that disc of the stereographic plane.",
            "arm6",
            ("ee",),
        ),
        DatasetInfo(
            "handover",
            2002,
            8,
            5,
            "equality",
            "Fixed 6-DOF arm (q[0:6]) hands an object to a mobile robot "
            "on 2 slide joints (q[6:8] = base x, y): site 'ee' coincides with the mobile robot's site 'tray' "
            "and its z-axis is straight up; h = [p_ee - p_tray, 2 (z_x, z_y) / (1 + z_z)].",
            "handover",
            ("ee", "tray"),
        ),
    )
}


def dataset_names() -> list[str]:
    """Every dataset name."""
    return sorted(DATASETS)


def dataset_info(name: str) -> DatasetInfo:
    """The :class:`DatasetInfo` of ``name``; raises UnknownName (listing the names) otherwise."""
    if name not in DATASETS:
        raise unknown_name_error("dataset", name, DATASETS)
    return DATASETS[name]
