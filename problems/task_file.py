"""Task files: a user's robot, start, goal and stages in TOML, read into a :class:`~problems.problem.Problem`.

::

    start = [0.0, 0.3, ...]              # d joint values
    goal = [0.5, -0.2, ...]

    [robot]
    mjcf = "scene.xml"                   # MJCF, or a URDF that MuJoCo compiles
    joints = ["shoulder", "elbow", ...]  # the planned joints, in configuration order
    keyframe = "home"                    # optional, name or index: the joints not planned

    [[stage]]
    name = "reach"
    constraint = "none"                  # free motion

    [[stage]]
    name = "carry"
    constraint = "upright.npz"           # a model saved by this project
    attach = { body = "cup", to = "hand" }
    goal = [...]                         # optional: the stage ends here

Paths are relative to the task file's folder. Every mistake (a missing or misspelt key, a wrong
type, an unknown joint or body, an endpoint of the wrong length, outside the joint limits or in
collision, a model of another dimension, a missing file) raises one of the project's errors with a
message that says what to change.

The stages' models are read with :func:`~learned_constraints.constraint.planning_model.load_for_planning`
(numpy and numba, no torch); each stage's ``LearnedConstraint.model.path`` is its model file.
"""

from __future__ import annotations

import os
import tomllib
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from learned_constraints.constraint.learned_constraint import LearnedConstraint
from learned_constraints.constraint.planning_model import load_for_planning
from learned_constraints.exceptions import DimensionMismatch, InvalidData, InvalidOption

from .problem import Problem
from .user_robot import Attachment, UserRobot

FREE = "none"
"""The ``constraint`` of a free stage."""
TASK_KEYS = ("name", "description", "start", "goal", "robot", "stage")
ROBOT_KEYS = ("mjcf", "joints", "keyframe")
STAGE_KEYS = ("name", "constraint", "attach", "goal")
ATTACH_KEYS = ("body", "to")


def load_task(path: str | os.PathLike) -> Problem:
    """The problem a task file describes (see the module docstring), ready for ``planners.plan``.

    Raises:
        InvalidOption: A missing, misspelt or mistyped key; an endpoint outside the joint limits
            or in collision; no stages.
        InvalidData: The file is not TOML, or MuJoCo cannot compile the model.
        DimensionMismatch: An endpoint or a stage model whose d differs from the planned joints.
        CheckpointError: A stage's model file is missing or corrupt.
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidOption(f"Task file '{path}' does not exist.")
    try:
        table = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InvalidData(f"Task file '{path}' is not valid TOML: {error}.") from None
    where = f"task file '{path}'"
    _check_keys(table, TASK_KEYS, ("start", "goal", "robot", "stage"), where)
    folder = path.parent
    robot_table = _table(table["robot"], "[robot]", where)
    _check_keys(robot_table, ROBOT_KEYS, ("mjcf", "joints"), f"[robot] of {where}")
    keyframe = robot_table.get("keyframe")
    if keyframe is not None and (isinstance(keyframe, bool) or not isinstance(keyframe, (int, str))):
        raise InvalidOption(f"[robot] keyframe in {where} must be a name or an index, got {keyframe!r}.")
    robot = UserRobot(
        _file(folder, robot_table["mjcf"], "[robot] mjcf", where),
        _strings(robot_table["joints"], "[robot] joints", where),
        keyframe,
    )
    d = robot.ambient_dim
    start = _configuration(table["start"], d, "start", where)
    goal = _configuration(table["goal"], d, "goal", where)
    stages = table["stage"]
    if not isinstance(stages, list) or not stages:
        raise InvalidOption(f"{where} has no stages: add at least one [[stage]] table.")
    names, constraints, attachments, goals = [], [], [], []
    for index, stage in enumerate(stages):
        stage = _table(stage, f"[[stage]] {index + 1}", where)
        label = f"[[stage]] {index + 1} of {where}"
        _check_keys(stage, STAGE_KEYS, ("constraint",), label)
        name = stage.get("name", f"stage {index + 1}")
        if not isinstance(name, str):
            raise InvalidOption(f"The name of {label} must be a string, got {name!r}.")
        names.append(name)
        constraints.append(_stage_constraint(stage["constraint"], folder, d, label))
        attachments.append(_attachments(stage.get("attach"), robot, label))
        goals.append(None if "goal" not in stage else _configuration(stage["goal"], d, f"goal of {label}", where))
    robot.check_configuration(start, "start", attachments[0])
    robot.check_configuration(goal, "goal", attachments[-1])
    for index, stage_goal in enumerate(goals):
        if stage_goal is not None:
            robot.check_configuration(stage_goal, f"goal of stage '{names[index]}'", attachments[index])
    name = table.get("name", path.stem)
    description = table.get("description", f"task file {path.name}")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            raise InvalidOption(f"'{key}' in {where} must be a string, got {value!r}.")
    return Problem(
        name=name,
        lower=robot.lower,
        upper=robot.upper,
        manifolds=(None,) * len(stages),
        start=start,
        goal=goal,
        validity=tuple(partial(_stage_checker, robot, attached) for attached in attachments),
        description=description,
        stage_names=tuple(names),
        plot=partial(_plot, robot, tuple(attachments)),
        constraints=tuple(constraints),
        stage_goals=tuple(goals),
    )


def _stage_checker(robot: UserRobot, attachments: tuple[Attachment, ...], start: np.ndarray | None = None):
    return robot.validity_checker(attachments, grasp=start)


def _plot(robot: UserRobot, attachments: tuple[tuple[Attachment, ...], ...], problem: Problem, result, png) -> None:
    """The robot along the plan; without one (no plan found), at the start and the goal."""
    if len(result.path):
        path, stage_index = result.path, result.stage_index
    else:
        path, stage_index = np.array([problem.start, problem.goal]), np.array([0, problem.n_stages - 1])
    robot.render_path(path, png, stage_index=stage_index, attachments=attachments)


def _check_keys(table: dict, allowed: tuple[str, ...], required: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in allowed:
            raise InvalidOption(f"Unknown key '{key}' in {where}. Allowed keys: {', '.join(allowed)}.")
    for key in required:
        if key not in table:
            raise InvalidOption(f"{where[0].upper()}{where[1:]} lacks '{key}'. Required keys: {', '.join(required)}.")


def _table(value: Any, label: str, where: str) -> dict:
    if not isinstance(value, dict):
        raise InvalidOption(f"{label} in {where} must be a table, got {value!r}.")
    return value


def _strings(value: Any, label: str, where: str) -> list[str]:
    if not isinstance(value, list) or not value or not all(isinstance(item, str) for item in value):
        raise InvalidOption(f"{label} in {where} must be a non-empty list of names, got {value!r}.")
    return value


def _file(folder: Path, value: Any, label: str, where: str) -> Path:
    if not isinstance(value, str) or not value:
        raise InvalidOption(f"{label} in {where} must be a file name, got {value!r}.")
    path = folder / value
    if not path.is_file():
        raise InvalidOption(f"{label} in {where} names '{path}', which does not exist.")
    return path


def _configuration(value: Any, ambient_dim: int, label: str, where: str) -> np.ndarray:
    numbers = isinstance(value, list) and all(
        isinstance(item, (int, float)) and not isinstance(item, bool) for item in value
    )
    if not numbers:
        raise InvalidOption(f"The {label} in {where} must be a list of numbers, got {value!r}.")
    if len(value) != ambient_dim:
        raise DimensionMismatch(
            f"The {label} in {where} has {len(value)} values, but the robot has {ambient_dim} planned joints."
        )
    q = np.array(value, dtype=np.float64)
    if not np.isfinite(q).all():
        raise InvalidOption(f"The {label} in {where} contains NaN or inf: {value}.")
    return q


def _stage_constraint(value: Any, folder: Path, ambient_dim: int, label: str) -> LearnedConstraint | None:
    if not isinstance(value, str) or not value:
        raise InvalidOption(f'The constraint of {label} must be "{FREE}" or a model file, got {value!r}.')
    if value == FREE:
        return None
    path = folder / value
    if not path.is_file():
        raise InvalidOption(f"The constraint of {label} names the model file '{path}', which does not exist.")
    model = load_for_planning(path)  # numpy and numba only: planning needs no torch
    if model.ambient_dim != ambient_dim:
        raise DimensionMismatch(
            f"The model '{path}' of {label} was trained with d={model.ambient_dim}, but the robot has "
            f"{ambient_dim} planned joints. Train it on configurations of these joints."
        )
    return LearnedConstraint(model)


def _attachments(value: Any, robot: UserRobot, label: str) -> tuple[Attachment, ...]:
    if value is None:
        return ()
    tables = value if isinstance(value, list) else [value]
    attachments = []
    for table in tables:
        table = _table(table, "attach", label)
        _check_keys(table, ATTACH_KEYS, ATTACH_KEYS, f"attach of {label}")
        for key in ATTACH_KEYS:
            if not isinstance(table[key], str):
                raise InvalidOption(f"attach {key} of {label} must be a body name, got {table[key]!r}.")
        attachments.append(Attachment(body=table["body"], to=table["to"]))
    robot.validity_checker(attachments)  # resolves the names: unknown bodies, no free joint, ...
    return tuple(attachments)
