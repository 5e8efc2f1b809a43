"""Interrupted and killed commands leave earlier results intact."""

import signal
import subprocess
import sys
import time

import numpy as np

import learned_constraints as lc


def _sphere_points(path, n=600, seed=0):
    X = np.random.default_rng(seed).normal(size=(n, 3))
    np.save(path, X / np.linalg.norm(X, axis=1, keepdims=True))


def _cli(*args):
    return [sys.executable, "-m", "learned_constraints", *args]


def _train(data, model, *options):
    """``train ecomann`` from ``data`` to ``model``, without the zero-set refinement these tests do not need."""
    return _cli("train", "ecomann", "--data", str(data), "--out", str(model), "--refinement-iterations", "0", *options)


def _default_sigint():
    """In the child before exec: a job started in the background (``cmd &``) inherits SIGINT
    ignored, and Python then never raises KeyboardInterrupt; Ctrl-C tests need it delivered."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_training(log_path, process, timeout=240.0):
    """Block until the training progress bar shows a finished epoch (its losses)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise AssertionError(f"training ended early: {log_path.read_text()}")
        text = log_path.read_text(errors="replace")
        if "epoch=" in text:
            return
        time.sleep(0.2)
    raise AssertionError("training never showed progress")


def test_killing_a_training_run_mid_epoch_keeps_the_previous_checkpoint(tmp_path):
    data, model = tmp_path / "sphere.npy", tmp_path / "model.npz"
    _sphere_points(data)
    subprocess.run(
        _train(data, model, "--epochs", "2"),
        check=True,
        capture_output=True,
    )
    before = model.read_bytes()
    reference = lc.load(model).h(np.eye(3))
    log = tmp_path / "stderr.txt"
    with open(log, "w") as stderr:
        process = subprocess.Popen(
            _train(data, model, "--epochs", "500", "--seed", "1"),
            stdout=subprocess.DEVNULL,
            stderr=stderr,
        )
        _wait_for_training(log, process)
        process.send_signal(signal.SIGKILL)
        process.wait()
    assert model.read_bytes() == before
    np.testing.assert_array_equal(lc.load(model).h(np.eye(3)), reference)


def test_ctrl_c_during_training_keeps_the_best_model_so_far_beside_the_output(tmp_path):
    data, model = tmp_path / "sphere.npy", tmp_path / "model.npz"
    _sphere_points(data)
    model.write_bytes(b"an earlier result")
    log = tmp_path / "stderr.txt"
    with open(log, "w") as stderr:
        process = subprocess.Popen(
            _train(data, model, "--epochs", "500"),
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            preexec_fn=_default_sigint,
        )
        _wait_for_training(log, process)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=120) == 130
    assert model.read_bytes() == b"an earlier result"
    kept = tmp_path / "model.interrupted.npz"
    message = log.read_text().replace("\r", "\n").strip().splitlines()[-1]
    assert "interrupted" in message and str(kept) in message
    restored = lc.load(kept)
    assert restored.ambient_dim == 3 and restored.codim == 1
    assert np.isfinite(restored.h(np.eye(3))).all()


PLAN_FOREVER = """
import sys, time
import ompl.util as ou
ou.setLogLevel(ou.LOG_NONE)
from planners import SMPOptions, plan
from problems import get_problem
problem = get_problem("hourglass")
options = SMPOptions(planner="rrtstar", max_iterations=10**9, patience=10**9, time_limit=600.0)
print("planning", flush=True)
started = time.monotonic()
try:
    plan(problem, options)
except KeyboardInterrupt:
    print(f"interrupted {time.monotonic() - started:.3f}", flush=True)
    sys.exit(130)
"""


def test_ctrl_c_during_planning_returns_promptly():
    process = subprocess.Popen(
        [sys.executable, "-c", PLAN_FOREVER],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    assert process.stdout.readline().strip() == "planning"
    time.sleep(2.0)
    sent = time.monotonic()
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "interrupted" in stdout
    assert time.monotonic() - sent < 5.0
