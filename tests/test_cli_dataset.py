"""``learned-constraints dataset``: writes the .npz, same seed same bytes, bad input exits 2 with one line."""

import re
import subprocess
import sys

import numpy as np
import pytest

from learned_constraints.data_files import read_points
from learned_constraints_cli.cli import main
from problems.datasets import ground_truth_for


def test_writes_a_dataset_file(tmp_path, capsys):
    out = tmp_path / "plane.npz"
    assert main(["dataset", "plane", "--out", str(out), "--n", "50", "--seed", "3", "--quiet"]) == 0
    assert "plane: wrote 50 points (d=3, l=1, equality)" in capsys.readouterr().out
    q, meta = read_points(out)
    assert q.shape == (50, 3) and meta["seed"] == 3 and meta["name"] == "plane"
    assert np.abs(ground_truth_for(meta).h(q)).max() < 1e-6
    again = tmp_path / "again.npz"
    assert main(["dataset", "plane", "--out", str(again), "--n", "50", "--seed", "3", "--quiet"]) == 0
    assert again.read_bytes() == out.read_bytes()


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["dataset", "cube", "--out", "{tmp}/x.npz"], "Unknown dataset 'cube'. Available: circle, handover, nav"),
        (["dataset", "nav", "--n", "0", "--out", "{tmp}/x.npz"], "--n must be >= 1, got 0"),
        (["dataset", "nav", "--seed", "1.5", "--out", "{tmp}/x.npz"], "argument --seed: invalid int value: '1.5'"),
        (["dataset", "nav", "--out", "{tmp}/missing/x.npz"], "Output folder .* does not exist"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, arguments, message):
    arguments = [a.replace("{tmp}", str(tmp_path)) for a in arguments]
    try:
        status = main(arguments)
    except SystemExit as stop:  # argparse's usage errors
        status = stop.code
    assert status == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0]
    assert re.search(message, lines[0])
    assert not (tmp_path / "x.npz").exists()


def test_the_console_script_prints_no_traceback(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "learned_constraints", "dataset", "cube", "--out", str(tmp_path / "x.npz")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "learned-constraints dataset: error: Unknown dataset 'cube'. Available: circle, handover, nav, orient, "
        "plane, sphere, tilt."
    ]
