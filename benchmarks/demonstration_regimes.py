"""ECoMaNN from demonstrations as people record them: uniform or strokes, exact or noisy, with outliers.

On the Franka Panda of ``examples/own_robot`` (7 joints, meshes, shelves), with the constraint of
``examples/own_robot/ground_truth.py`` (gripper pointing down at a fixed height, l = 3), for each
data regime: record the demonstrations (uniform: ``record_demonstrations.py``, drawn and projected
onto the truth; strokes: ``record_strokes.py``, a simulated operator tracked by mink's differential
IK, which never sees the truth), train ECoMaNN at its defaults on the gripper site's pose with l left to
estimate, and plan ``task.toml`` (``--project-endpoints``) for several seeds. The truth only
scores: the l estimated, the projection success of probes 0.03 rad (per joint, Gaussian) off the
true constraint, and every plan's largest true error along its constrained stage, against the
demonstrations' own median and worst error (over the points recorded on the constraint).

    python -m benchmarks.demonstration_regimes [--seeds 5] [--write]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import learned_constraints as lc
from benchmarks.results_page import REPO, add_write_options, write_section
from learned_constraints.kinematic_features import KinematicFeatures

EXAMPLE = REPO / "examples" / "own_robot"
sys.path.insert(0, str(EXAMPLE))
import ground_truth  # noqa: E402  (the example's own scripts, not a package)
import record_demonstrations  # noqa: E402
import record_strokes  # noqa: E402
import scene  # noqa: E402

JOINT_NOISE = 1e-3
"""Encoder noise of the noisy regimes [rad]."""
HAND_POSITION_NOISE, HAND_ANGLE_NOISE = 1e-3, 2e-3
"""The operator's hand in the noisy stroke regimes [m], [rad]."""


@dataclass(frozen=True)
class Regime:
    """One way of recording the demonstrations."""

    name: str
    strokes: int = 0  # 0: uniform samples
    points_per_stroke: int = 200
    noisy: bool = False
    outlier_share: float = 0.0


REGIMES = (
    Regime("uniform, exact"),
    Regime("uniform, noise", noisy=True),
    Regime("10 strokes, exact", strokes=10),
    Regime("10 strokes, noise", strokes=10, noisy=True),
    Regime("10 strokes, noise, 5 % outliers", strokes=10, noisy=True, outlier_share=0.05),
    Regime("40 strokes, exact", strokes=40, points_per_stroke=100),
    Regime("40 strokes, noise", strokes=40, points_per_stroke=100, noisy=True),
    Regime("40 strokes, noise, 5 % outliers", strokes=40, points_per_stroke=100, noisy=True, outlier_share=0.05),
)


def record(model: mujoco.MjModel, regime: Regime, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The regime's demonstrations: ``(X (N, 7), labels (N,) or None, on-constraint mask (N,))``."""
    if not regime.strokes:
        options = record_demonstrations.RecordingOptions(
            n_samples=2000, seed=seed, joint_noise=JOINT_NOISE if regime.noisy else 0.0
        )
        X, _ = record_demonstrations.record_demonstrations(model, scene.GRIP_SITE, options)
        return X, None, np.ones(len(X), dtype=bool)
    options = record_strokes.StrokeOptions(
        n_strokes=regime.strokes,
        points_per_stroke=regime.points_per_stroke,
        seed=seed,
        hand_position_noise=HAND_POSITION_NOISE if regime.noisy else 0.0,
        hand_angle_noise=HAND_ANGLE_NOISE if regime.noisy else 0.0,
        joint_noise=JOINT_NOISE if regime.noisy else 0.0,
        outlier_share=regime.outlier_share,
        progress=False,
    )
    strokes, statistics = record_strokes.record_strokes(model, options)
    labels = np.concatenate([np.full(len(stroke), index) for index, stroke in enumerate(strokes)])
    return np.concatenate(strokes), labels, ~np.concatenate(statistics.transition)


def probes(model: mujoco.MjModel, n: int = 300, seed: int = 7) -> np.ndarray:
    """Starts 0.03 rad (per joint) off configurations of the true constraint, shape (n, 7)."""
    options = record_demonstrations.RecordingOptions(n_samples=n, seed=seed)
    on_truth, _ = record_demonstrations.record_demonstrations(model, scene.GRIP_SITE, options)
    return on_truth + np.random.default_rng(seed).normal(scale=0.03, size=on_truth.shape)


def measure(regime: Regime, seeds: int, folder: Path) -> dict:
    """Record, train, probe and plan one regime; the row of the table."""
    model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    X, labels, on_constraint = record(model, regime, seed=0)
    demo_position, demo_angle = ground_truth.true_errors(model, X[on_constraint])
    features = KinematicFeatures.from_mjcf(folder / "scene.xml", scene.ARM_JOINTS, [scene.GRIP_SITE], keyframe="home")
    started = time.perf_counter()
    learned = lc.ECoMaNN(features=features, progress=False).fit(X, demonstrations=labels)
    train_s = time.perf_counter() - started
    learned.save(folder / "pointing_down.npz")
    starts = probes(model)
    landed, converged = learned.project(starts)
    landed_position, landed_angle = ground_truth.true_errors(model, landed[converged])
    plans = []
    for seed in range(seeds):  # one process per plan, as a user runs it: OMPL seeds only a fresh process
        command = [sys.executable, "-m", "learned_constraints", "plan", "task.toml", "--project-endpoints"]
        done = subprocess.run([*command, "--json", "--seed", str(seed)], cwd=folder, capture_output=True, text=True)
        if done.returncode not in (0, 1):
            raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-3000:]}")
        result = json.loads(done.stdout)
        row = {"solved": result["solved"], "time_s": result["time_s"]}
        if result["solved"]:
            path, stage_index = np.array(result["path"]), np.array(result["stage_index"])
            carry = path[stage_index == 1]
            if len(carry) > 2:
                carry = carry[1:-1]  # without the transition point and the projected goal's step
            position, angle = ground_truth.true_errors(model, carry)
            row |= {"position": float(position.max()), "angle": float(angle.max())}
        plans.append(row)
    return {
        "regime": regime.name,
        "n_points": len(X),
        "set_aside": int(learned.set_aside_.sum()),
        "off_constraint": int((~on_constraint).sum()),
        "codim": learned.codim,
        "model": "affine" if learned.hidden_sizes_ == () else "network",
        "train_s": train_s,
        "projection_success": float(converged.mean()),
        "probe_position": float(np.median(landed_position)),
        "probe_angle": float(np.median(landed_angle)),
        "demo_position": (float(np.median(demo_position)), float(demo_position.max())),
        "demo_angle": (float(np.median(demo_angle)), float(demo_angle.max())),
        "plans": plans,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=5, help="planning seeds per regime (default 5)")
    parser.add_argument("--regimes", type=int, default=len(REGIMES), help=argparse.SUPPRESS)  # the test's short run
    add_write_options(parser)
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        shutil.copy(EXAMPLE / "task.toml", folder)
        scene.write_scene(folder)
        for regime in REGIMES[: args.regimes]:
            row = measure(regime, args.seeds, folder)
            rows.append(row)
            print(_line(row), flush=True)
    if args.write:
        write_section("demonstration_regimes", f"python -m benchmarks.demonstration_regimes --seeds {args.seeds} "
                      "--write", _table(rows, args.seeds), args.page)  # fmt: skip
    return 0


def _worst(row: dict, key: str) -> float:
    values = [plan[key] for plan in row["plans"] if plan["solved"]]
    return max(values) if values else float("nan")


def _line(row: dict) -> str:
    solved = sum(plan["solved"] for plan in row["plans"])
    return (
        f"{row['regime']}: l={row['codim']} ({row['model']}), trained in {row['train_s']:.1f} s, set aside "
        f"{row['set_aside']} (off the constraint: {row['off_constraint']}), "
        f"projection {row['projection_success']:.1%}; "
        f"{solved}/{len(row['plans'])} solved, worst plan error {_worst(row, 'position') * 1e3:.2f} mm, "
        f"{_worst(row, 'angle'):.4f} rad; demonstrations median/worst {row['demo_position'][0] * 1e3:.2f}/"
        f"{row['demo_position'][1] * 1e3:.2f} mm, {row['demo_angle'][0]:.4f}/{row['demo_angle'][1]:.4f} rad"
    )


def _table(rows: list[dict], seeds: int) -> str:
    lines = [
        "## Learning from recorded demonstrations (examples/own_robot)",
        "",
        f'The Franka Panda, "gripper pointing down at {ground_truth.HEIGHT:g} m" (l = 3). Uniform: 2000 '
        "configurations drawn and projected onto the truth; strokes: `record_strokes.py`'s simulated operator "
        f"(mink differential IK), 10 strokes of 200 points or 40 of 100. Noise: encoder {JOINT_NOISE:g} rad per "
        f"joint, and in strokes the hand {HAND_POSITION_NOISE * 1e3:g} mm / {HAND_ANGLE_NOISE:g} rad; outliers: "
        "5 % of the points lower or lift the tool (off the constraint). ECoMaNN at its defaults "
        "on the gripper site's pose (h: the affine one or the network, as it chose), l estimated. "
        "Projection: 300 starts 0.03 rad off the truth, share converged "
        "and the "
        f"median true error of the landings. Plans: `task.toml` with `--project-endpoints`, {seeds} seeds, the "
        "largest true error over every point of every plan's constrained stage; demonstrations: median / worst "
        "true error of the points recorded on the constraint.",
        "",
        "| regime | points | l | h | set aside (off) | train | projection | solved | worst plan error "
        "| demonstrations' error |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        solved = sum(plan["solved"] for plan in row["plans"])
        lines.append(
            f"| {row['regime']} | {row['n_points']} | {row['codim']} | {row['model']} | {row['set_aside']} "
            f"({row['off_constraint']}) | {row['train_s']:.1f} s | {row['projection_success']:.1%}, "
            f"{row['probe_position'] * 1e3:.3f} mm, {row['probe_angle']:.1e} rad | {solved} of {len(row['plans'])} "
            f"| {_worst(row, 'position') * 1e3:.3f} mm, {_worst(row, 'angle'):.1e} rad "
            f"| {row['demo_position'][0] * 1e3:.2f} / {row['demo_position'][1] * 1e3:.2f} mm, "
            f"{row['demo_angle'][0]:.1e} / {row['demo_angle'][1]:.1e} rad |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
