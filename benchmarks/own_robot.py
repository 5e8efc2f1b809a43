"""The "plan with your own robot" example end to end, measured against the ground truth it never sees.

Runs what the README's "Plan with your own robot" runs, through the command line, in a scratch
folder: write the Panda scene, record demonstrations, train ECoMaNN on the gripper site's pose,
plan ``task.toml`` for several seeds. Then scores each plan with what only this script knows:
the true constraint (gripper pointing down at a fixed height, ``examples/own_robot/ground_truth.py``:
the height and the tilt errors) at every point of the constrained stage, MuJoCo's
own contacts at every point, and the largest step between consecutive points.

    python -m benchmarks.own_robot [--n 5000] [--epochs E] [--seeds 5] [--write]
        [--mining-rounds R] [--refinement-iterations I] [--hidden W,W,...] [--plan-time SECONDS]

``--write`` puts the table into docs/results.md and the picture of the first seed into
docs/figures/own-robot.png (``figures/own-robot.png`` beside the page). The options of the second
line make a small, quick run (the test of ``--write``): they are passed to ``learned-constraints
train`` (default: ECoMaNN's) and, as ``--time``, to ``learned-constraints plan`` (default: its 60 s).
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from benchmarks.results_page import REPO, add_write_options, write_section

EXAMPLE = REPO / "examples" / "own_robot"
FIGURE = Path("figures") / "own-robot.png"
"""The picture of the first seed's plan, relative to the results page's folder (docs/)."""
sys.path.insert(0, str(EXAMPLE))
import ground_truth  # noqa: E402  (the example's own scripts, not a package)
import scene  # noqa: E402


def run(command: list[str], folder: Path) -> tuple[subprocess.CompletedProcess, float]:
    """A command in ``folder``; fails loudly. Returns the process and its wall time [s]."""
    started = time.perf_counter()
    done = subprocess.run(command, cwd=folder, capture_output=True, text=True)
    if done.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-3000:]}")
    return done, time.perf_counter() - started


def score(folder: Path, result: dict) -> dict:
    """The plan against the ground truth and MuJoCo's contacts."""
    model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    data = mujoco.MjData(model)
    path, stage_index = np.array(result["path"]), np.array(result["stage_index"])
    carry = path[stage_index == 1]
    if len(carry) > 2:
        carry = carry[1:-1]  # without the transition point and the projected goal's step
    position_error, angle_error = ground_truth.true_errors(model, carry)
    robot, arm = scene.robot_geoms(model), [model.joint(name).qposadr[0] for name in scene.ARM_JOINTS]
    in_contact = 0
    for q in path:
        data.qpos[:] = scene.home_qpos()
        data.qpos[arm] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        in_contact += scene.count_robot_contacts(data, robot) > 0
    return {
        "max_position_error": float(position_error.max()),
        "median_position_error": float(np.median(position_error)),
        "max_angle_error": float(angle_error.max()),
        "median_angle_error": float(np.median(angle_error)),
        "points_in_contact": int(in_contact),
        "largest_step": float(np.linalg.norm(np.diff(path, axis=0), axis=1).max()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=5000, help="demonstrations (default 5000)")
    parser.add_argument("--epochs", type=int, default=None, help="training epochs (default: ECoMaNN's)")
    parser.add_argument("--seeds", type=int, default=5, help="planning seeds (default 5)")
    parser.add_argument("--mining-rounds", type=int, default=None, help="mining rounds (default: ECoMaNN's)")
    parser.add_argument(
        "--refinement-iterations", type=int, default=None, help="zero-set refinement iterations (default: ECoMaNN's)"
    )
    parser.add_argument("--hidden", default=None, metavar="W,W,...", help="hidden widths (default: ECoMaNN's)")
    parser.add_argument(
        "--plan-time", type=float, default=None, metavar="SECONDS", help="time cap per plan [s] (default: plan's 60)"
    )
    add_write_options(parser)
    args = parser.parse_args(argv)
    cli = [sys.executable, "-m", "learned_constraints"]
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        shutil.copy(EXAMPLE / "task.toml", folder)
        run([sys.executable, str(EXAMPLE / "scene.py"), "--out-dir", str(folder)], folder)
        _, record_s = run(
            [sys.executable, str(EXAMPLE / "record_demonstrations.py"), "-n", str(args.n), "--scene", "scene.xml"]
            + ["--out", "demonstrations.npy"],
            folder,
        )
        train = [*cli, "train", "ecomann", "--data", "demonstrations.npy", "--out", "pointing_down.npz", "--quiet"]
        train += ["--codim", "3", "--robot", "scene.xml", "--joints", ",".join(scene.ARM_JOINTS)]
        train += ["--sites", scene.GRIP_SITE, "--keyframe", "home"]
        for option, value in _training_options(args).items():
            train += [option, str(value)]
        _, train_s = run(train, folder)
        print(f"recorded {args.n} demonstrations in {record_s:.1f} s, trained in {train_s:.1f} s", flush=True)
        rows = []
        for seed in range(args.seeds):
            plot = ["--plot", "plan.png"] if seed == 0 else []
            time_cap = [] if args.plan_time is None else ["--time", repr(args.plan_time)]
            done, wall_s = run(
                [*cli, "plan", "task.toml", "--project-endpoints", "--json", "--seed", str(seed), *plot, *time_cap],
                folder,
            )
            result = json.loads(done.stdout)
            row = {"seed": seed, "solved": result["solved"], "time_s": result["time_s"], "wall_s": wall_s}
            if result["solved"]:
                row |= {"path_length": result["path_length"], **score(folder, result)}
            rows.append(row)
            print(json.dumps(row), flush=True)
        if args.write and (folder / "plan.png").is_file():
            figure = args.page.parent / FIGURE
            figure.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(folder / "plan.png", figure)
    if args.write:
        write_section("own_robot", _command(args), _table(rows, args, record_s, train_s), args.page)
    return 0


def _command(args: argparse.Namespace) -> str:
    """The command line of this run, as a user would type it (without the tests' ``--page``)."""
    training = _training_options(args)
    words = ["python -m benchmarks.own_robot", f"--n {args.n}"]
    words += [f"--epochs {args.epochs}"] if "--epochs" in training else []
    words.append(f"--seeds {args.seeds}")
    words += [f"{option} {value}" for option, value in training.items() if option != "--epochs"]
    words += [] if args.plan_time is None else [f"--plan-time {args.plan_time:g}"]
    return " ".join([*words, "--write"])


def _training_options(args: argparse.Namespace) -> dict[str, object]:
    """The options of ``learned-constraints train`` that this run sets (the others keep ECoMaNN's defaults)."""
    chosen = {"--epochs": args.epochs, "--mining-rounds": args.mining_rounds}
    chosen |= {"--refinement-iterations": args.refinement_iterations, "--hidden": args.hidden}
    return {option: value for option, value in chosen.items() if value is not None}


_COUNTED = (("--mining-rounds", "mining rounds"), ("--refinement-iterations", "refinement iterations"))


def _table(rows: list[dict], args: argparse.Namespace, record_s: float, train_s: float) -> str:
    solved = [row for row in rows if row["solved"]]
    chosen = _training_options(args)
    training = ["default epochs" if args.epochs is None else f"{args.epochs} epochs"]
    training += [f"{chosen[option]} {label}" for option, label in _COUNTED if option in chosen]
    training += [f"hidden widths {args.hidden}"] if "--hidden" in chosen else []
    time_cap = "" if args.plan_time is None else f" --time {args.plan_time:g}"
    lines = [
        "## Plan with your own robot (examples/own_robot)",
        "",
        f'The Franka Panda, {args.n} demonstrations of "gripper pointing down at {ground_truth.HEIGHT:g} m" '
        f"(uniform, exact: `record_demonstrations.py`) recorded in {record_s:.1f} s, "
        f"ECoMaNN on the gripper site's pose trained in {train_s:.1f} s ({', '.join(training)}), `plan task.toml "
        f"--project-endpoints{time_cap}` per seed. True errors at every point of the constrained stage: height, "
        "|p_z - z0| [mm], and tilt, the angle between the gripper axis and straight down [deg]; contacts: path "
        "points where MuJoCo reports a contact of the robot.",
        "",
        "| seed | solved | plan time | wall time | length | max height error | median height error "
        "| max tilt | median tilt | points in contact | largest step |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        if not row["solved"]:
            lines.append(f"| {row['seed']} | no | {row['time_s']:.1f} s | {row['wall_s']:.1f} s | | | | | | | |")
            continue
        lines.append(
            f"| {row['seed']} | yes | {row['time_s']:.1f} s | {row['wall_s']:.1f} s | {row['path_length']:.2f} | "
            f"{row['max_position_error'] * 1e3:.2f} mm | {row['median_position_error'] * 1e3:.2f} mm | "
            f"{np.degrees(row['max_angle_error']):.2f} deg | {np.degrees(row['median_angle_error']):.2f} deg | "
            f"{row['points_in_contact']} | "
            f"{row['largest_step']:.3f} |"
        )
    if solved:
        lines += ["", f"{len(solved)} of {len(rows)} solved; median plan time "
                  f"{statistics.median(row['time_s'] for row in solved):.1f} s."]  # fmt: skip
    unplotted = [row["wall_s"] - row["time_s"] for row in rows[1:]]
    if unplotted:
        lines[-1] += (
            f" The whole command beyond its plan time (start-up, loading the robot and the model, writing the "
            f"result), seeds 1 to {len(rows) - 1} (seed 0 also draws the picture): median "
            f"{statistics.median(unplotted):.2f} s, at most {max(unplotted):.2f} s."
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
