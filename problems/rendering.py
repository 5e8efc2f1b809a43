"""Offscreen MuJoCo pictures of a robot plan: ghosted poses along the path and the end-effector trace.

Rendering needs an OpenGL context without a display. MuJoCo picks its backend once, when it is
first imported, from ``MUJOCO_GL``; where that is unset and there is no display, rendering here
switches to EGL itself (``_ensure_headless_context``), so no module sets the variable on import.
Mesa's software EGL renders on the CPU, so every frame is slow there.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
import numpy.typing as npt

from learned_constraints.atomic_files import atomic_write, check_writable_destination
from learned_constraints.exceptions import InvalidOption, unknown_name_error

from .robots import site_id

TRACE_RGBA = np.array([1.0, 0.85, 0.1, 1.0], dtype=np.float32)


def _ensure_headless_context() -> None:
    """Use EGL when MUJOCO_GL chose no headless backend (it is usually unset) and there is no display.

    MuJoCo picks its OpenGL backend once, when it is first imported (by whichever module came
    first); without a display its default (GLFW) cannot render.
    """
    from mujoco.rendering.classic import gl_context

    if gl_context._MUJOCO_GL in ("egl", "osmesa") or os.environ.get("DISPLAY"):
        return
    from mujoco.egl import GLContext

    gl_context.GLContext = GLContext


def _camera(azimuth: float, elevation: float, distance: float | None, lookat: npt.ArrayLike | None) -> mujoco.MjvCamera:
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = (0.45, 0.0, 0.45) if lookat is None else np.asarray(lookat, dtype=np.float64)
    camera.azimuth = azimuth
    camera.elevation = elevation
    camera.distance = 2.6 if distance is None else distance
    return camera


def render_path(
    models: Sequence[mujoco.MjModel],
    path: npt.ArrayLike,
    out: str | os.PathLike,
    stage_index: npt.ArrayLike | None = None,
    site: str | None = "ee",
    n_ghosts: int = 6,
    width: int = 640,
    height: int = 480,
    azimuth: float = 200.0,
    elevation: float = -30.0,
    distance: float | None = None,
    lookat: npt.ArrayLike | None = None,
    trace_body: str | None = None,
) -> None:
    """Write a PNG of a robot path: the final pose, translucent poses along the way, the EE trace.

    Args:
        models: The scene of each stage (its attached objects differ); one model for every stage is fine.
        path: Configurations, shape (M, d), d <= nq of the models: each row is written into
            ``qpos[:d]`` (rows of the full ``qpos`` when d = nq).
        out: Destination ``.png`` (its folder must exist).
        stage_index: Stage of each configuration, shape (M,); default all 0.
        site: The site whose positions draw the trace; None: no trace (unless ``trace_body``).
        n_ghosts: Translucent intermediate poses.
        width: Image width [px].
        height: Image height [px].
        azimuth: Camera azimuth [deg].
        elevation: Camera elevation [deg].
        distance: Camera distance [m]; default 2.6.
        lookat: Point the camera looks at, shape (3,) [m]; default (0.45, 0, 0.45).
        trace_body: A body whose origins draw the trace instead of ``site``.

    Raises:
        InvalidOption: An empty path, a bad ``stage_index``, or a missing output folder.
        UnknownName: No such site or body in a model; the message lists them.
    """
    import matplotlib.image

    check_writable_destination(out)
    path = np.asarray(path, dtype=np.float64)
    if path.ndim != 2 or len(path) == 0:
        raise InvalidOption(f"The path must have shape (M, d) with M >= 1, got {path.shape}.")
    stages = np.zeros(len(path), dtype=int) if stage_index is None else np.asarray(stage_index, dtype=int)
    if stages.shape != (len(path),) or stages.min() < 0 or stages.max() >= len(models):
        raise InvalidOption("stage_index must give, for every configuration, a stage with a model.")
    d = path.shape[1]
    datas = [mujoco.MjData(model) for model in models]
    traced: list[int] = []  # per stage: the traced body or site
    if trace_body is not None:
        traced = [_body_id(model, trace_body) for model in models]
    elif site is not None:
        traced = [site_id(model, site) for model in models]

    def posed(i: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        model, data = models[stages[i]], datas[stages[i]]
        data.qpos[:d] = path[i]
        mujoco.mj_forward(model, data)
        return model, data

    final_model, final_data = posed(len(path) - 1)
    option = mujoco.MjvOption()
    perturb = mujoco.MjvPerturb()
    camera = _camera(azimuth, elevation, distance, lookat)
    _ensure_headless_context()
    renderer = mujoco.Renderer(final_model, height=height, width=width)
    try:
        renderer.update_scene(final_data, camera=camera)
        scene = renderer.scene
        for i in np.unique(np.linspace(0, len(path) - 1, n_ghosts + 1)[:-1].round().astype(int)):
            model, data = posed(int(i))
            first = scene.ngeom
            mujoco.mjv_addGeoms(model, data, option, perturb, int(mujoco.mjtCatBit.mjCAT_DYNAMIC), scene)
            for g in range(first, scene.ngeom):
                scene.geoms[g].rgba[3] = 0.3
        for i in range(len(path) if traced else 0):
            if scene.ngeom >= scene.maxgeom:
                break
            _, data = posed(i)
            index = traced[stages[i]]
            position = data.xpos[index] if trace_body is not None else data.site_xpos[index]
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                int(mujoco.mjtGeom.mjGEOM_SPHERE),
                np.array([0.008, 0.0, 0.0]),
                position.copy(),
                np.eye(3).ravel(),
                TRACE_RGBA,
            )
            scene.ngeom += 1
        pixels = renderer.render()
    finally:
        renderer.close()
    with atomic_write(out, "wb") as handle:
        matplotlib.image.imsave(handle, pixels, format="png")


def _body_id(model: mujoco.MjModel, name: str) -> int:
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if index < 0:
        raise unknown_name_error("body", name, [model.body(i).name for i in range(model.nbody)])
    return int(index)


def robot_plot(label: Sequence[str], models: Sequence[mujoco.MjModel], **camera) -> Callable:
    """A ``Problem.plot`` callback: ``plot(problem, result, png)`` renders the plan's path (or, when
    the plan failed, the start and the goal).

    Args:
        label: (robot, scene) the models come from.
        models: One scene per stage.
        camera: Passed to :func:`render_path` (azimuth, elevation, distance).
    """

    def plot(problem, result, out: str) -> None:
        if getattr(result, "solved", False) and len(result.path):
            render_path(models, result.path, out, stage_index=result.stage_index, **camera)
        else:  # no plan: show the task, start and goal
            path = np.array([problem.start, problem.goal])
            render_path(models, path, out, stage_index=[0, len(models) - 1], n_ghosts=1, **camera)

    return plot
