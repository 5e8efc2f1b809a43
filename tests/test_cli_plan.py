"""``learned-constraints plan``: exit statuses, one-line errors, the JSON the README documents, the picture."""

import json
import subprocess
import sys

import pytest


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "learned_constraints", *args], capture_output=True, text=True)


def test_plan_json_has_the_interface_fields(tmp_path):
    picture = tmp_path / "plan.png"
    completed = run_cli("plan", "hourglass", "--seed", "1", "--json", "--plot", str(picture))
    assert completed.returncode == 0, completed.stderr
    result = json.loads(completed.stdout)
    for key in ("solved", "time_s", "path_length", "max_violation", "stages", "path"):
        assert key in result
    assert result["solved"] is True
    assert len(result["stages"]) == 3
    assert len(result["path"][0]) == 3
    assert result["max_violation"] < 1e-3
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "args, message",
    [
        (["plan", "no-such-problem"], "Unknown problem 'no-such-problem'. Available: "),
        (["plan", "hourglass", "--planner", "dijkstra"], "Unknown planner 'dijkstra'"),
        (["plan", "hourglass", "--time", "-3"], "time_limit must be > 0"),
        (["plan", "hourglass", "--time", "0"], "time_limit must be > 0"),
        (["plan", "hourglass", "--seed", "1.5"], "invalid int value"),
        (["plan", "hourglass", "--constraint", "/nonexistent/model.npz"], "does not exist"),
        (["plan", "hourglass", "--plot", "/nonexistent/dir/plan.png"], "does not exist"),
        (["no-such-command"], "invalid choice"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message):
    completed = run_cli(*args)
    assert completed.returncode == 2
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1, completed.stderr
    assert message in lines[0]
    assert "Traceback" not in completed.stderr


def test_model_file_that_is_not_ours_exits_2(tmp_path):
    foreign = tmp_path / "model.npz"
    foreign.write_bytes(b"this is not a model")
    completed = run_cli("plan", "hourglass", "--constraint", str(foreign))
    assert completed.returncode == 2
    assert "Cannot read model file" in completed.stderr


def test_a_learned_first_stage_that_misses_the_start_is_refused_unless_projection_is_asked_for(tmp_path):
    import learned_constraints as lc
    from problems.datasets import generate_dataset

    X, _ = generate_dataset("plane", n=300, seed=0, progress=False)
    model = tmp_path / "plane.npz"
    lc.ECoMaNN(refinement_iterations=0, epochs=1, mining_rounds=0, progress=False).fit(X).save(
        model
    )  # arm-plane's first stage
    refused = run_cli("plan", "arm-plane", "--constraint", str(model), "--planner", "rrtconnect")
    assert refused.returncode == 2
    assert len(refused.stderr.strip().splitlines()) == 1 and "Traceback" not in refused.stderr
    assert "The start is off the constraint of stage" in refused.stderr and "--project-endpoints" in refused.stderr
    args = (
        "plan",
        "arm-plane",
        "--constraint",
        str(model),
        "--planner",
        "rrtconnect",
        "--time",
        "20",
        "--project-endpoints",
    )
    assert run_cli(*args, "--json").returncode in (0, 1)  # planned (solved or not), not refused
