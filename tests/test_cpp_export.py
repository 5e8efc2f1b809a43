"""Tests of ``learned-constraints export --format cpp`` (learned_constraints/export/cpp.py).

The exported header is compiled against the system OMPL (Debian's libompl-dev) into
tests/cpp/plan_sphere.cpp, which evaluates the constraint and plans on a learned sphere; the
results are compared with the Python model. ``make setup`` (``scripts/install_cpp_deps.sh``) installs
the compiler, OMPL, Eigen and CMake as root; the tests never install. Without them those tests are
skipped, except in CI (``CI`` set), where they fail.
"""

from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import ompl.base as ob
import pytest
import torch

import learned_constraints as lc
from learned_constraints.constraint.compiled_mlp import NOT_CONVERGED, OK, mlp_kernels
from learned_constraints.export.cpp import export_cpp
from learned_constraints.newton import project_points
from learned_constraints_cli.cli import main

REPO = Path(__file__).resolve().parents[1]
CPP_DIR = REPO / "tests" / "cpp"
CLASS_NAME = "LearnedSphereConstraint"
GAP_HALF_WIDTH = 0.15  # [rad], the passage through the blocked ring |z| < 0.1
SPHERE_FIT = 1e-2
"""Largest distance of the planned path from the true unit sphere. The test's ECoMaNN (3000 points,
6 epochs, no mining rounds, 10 zero-set refinement iterations, seed 1) is a short schedule that
stays well inside it."""


# -- tool chain -----------------------------------------------------------------------------------
def _find_toolchain() -> tuple[str, list[str]] | None:
    compiler = shutil.which("g++") or shutil.which("c++")
    ompl = sorted(glob.glob("/usr/include/ompl-*/ompl/base/Constraint.h"))
    eigen = Path("/usr/include/eigen3/Eigen/Core")
    if compiler is None or not ompl or not eigen.is_file():
        return None
    ompl_include = str(Path(ompl[-1]).parents[2])
    return compiler, [f"-I{ompl_include}", "-I/usr/include/eigen3"]


def _missing(tool: str) -> None:
    """Skip for want of ``tool``; in CI, where ``make setup`` installs it, fail instead."""
    reason = f"{tool} is not installed; `make setup` as root (scripts/install_cpp_deps.sh) installs it"
    if os.environ.get("CI"):
        pytest.fail(f"CI must have what the C++ export tests need: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def toolchain() -> tuple[str, list[str]]:
    """(compiler, include flags); skips (fails in CI) without g++, OMPL and Eigen headers."""
    found = _find_toolchain()
    if found is None:
        _missing("a C++ compiler with OMPL and Eigen headers (/usr/include/ompl-*/, /usr/include/eigen3/)")
    return found


def _start_compile(toolchain, arguments: list[str], output: Path) -> subprocess.Popen:
    compiler, includes = toolchain
    return subprocess.Popen(
        [compiler, "-O2", "-std=c++14", "-Wall", "-Wextra", "-Werror", *includes, *arguments, "-o", str(output)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _start_constraint_compile(toolchain, export_dir: Path, class_name: str, output: Path) -> subprocess.Popen:
    """Compile learned_constraint.cpp (the exported header's translation unit) in the background."""
    arguments = [f"-I{export_dir}", f'-DLC_CONSTRAINT_HEADER="{class_name}.h"', f"-DLC_CONSTRAINT_CLASS={class_name}",
                 "-c", str(CPP_DIR / "learned_constraint.cpp")]  # fmt: skip
    return _start_compile(toolchain, arguments, output)


def _finish(build: tuple[subprocess.Popen, Path]) -> Path:
    process, output = build
    log = process.communicate()[0] if process.returncode is None else ""
    assert process.returncode == 0, log
    return output


@pytest.fixture(scope="module")
def planner_object(toolchain, tmp_path_factory):
    """plan_sphere.cpp being compiled in the background (it does not depend on the model)."""
    output = tmp_path_factory.mktemp("planner") / "plan_sphere.o"
    process = _start_compile(toolchain, ["-c", str(CPP_DIR / "plan_sphere.cpp")], output)
    yield process, output
    if process.poll() is None:
        process.kill()
        process.wait()


@pytest.fixture(scope="module")
def two_constraint_object(toolchain, tmp_path_factory):
    """The l = 2 stand-in exported and being compiled in the background."""
    folder = tmp_path_factory.mktemp("two")
    export_cpp(TwoConstraintMLP(), folder / "export", class_name="TwoConstraints")
    process = _start_constraint_compile(toolchain, folder / "export", "TwoConstraints", folder / "two.o")
    yield process, folder / "two.o"
    if process.poll() is None:
        process.kill()
        process.wait()


@pytest.fixture(scope="module", autouse=True)
def _start_builds_early(request):
    """Start the model-independent compiles at once, so that they overlap the model's training."""
    if _find_toolchain() is not None:
        request.getfixturevalue("planner_object")
        request.getfixturevalue("two_constraint_object")


def _link(toolchain, planner_object, constraint_object, out: Path) -> Path:
    compiler, _ = toolchain
    objects = [str(_finish(planner_object)), str(_finish(constraint_object))]
    linked = subprocess.run([compiler, *objects, "-o", str(out), "-lompl"], capture_output=True, text=True)
    assert linked.returncode == 0, linked.stderr
    return out


# -- models -------------------------------------------------------------------------------------
def _sphere_points(n: int, seed: int) -> np.ndarray:
    points = np.random.default_rng(seed).normal(size=(n, 3))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def sphere_model_path(tmp_path_factory) -> Path:
    """A real ECoMaNN fitted on unit-sphere samples with a short schedule, saved to disk."""
    torch.set_num_threads(1)
    model = lc.ECoMaNN(refinement_iterations=10, codim=1, epochs=6, mining_rounds=0, progress=False, seed=1)
    model.fit(_sphere_points(3000, seed=0))
    path = tmp_path_factory.mktemp("model") / "sphere.npz"
    model.save(path)
    return path


@pytest.fixture(scope="module")
def sphere_model(sphere_model_path):
    return lc.load(sphere_model_path)


@pytest.fixture(scope="module")
def sphere_export(sphere_model_path, tmp_path_factory) -> Path:
    """The model exported through the command line."""
    out = tmp_path_factory.mktemp("export") / "sphere_cpp"
    command = ["export", str(sphere_model_path), "--format", "cpp", "--out", str(out), "--class-name", CLASS_NAME]
    assert main(command) == 0
    return out


@pytest.fixture(scope="module")
def readme_build(toolchain, sphere_export, tmp_path_factory):
    """The exported README's main.cpp and CMakeLists.txt, being built with CMake in the background."""
    if shutil.which("cmake") is None:
        yield None
        return
    readme = (sphere_export / "README.md").read_text()
    project = tmp_path_factory.mktemp("readme")
    (project / "learned").mkdir()
    shutil.copy(sphere_export / f"{CLASS_NAME}.h", project / "learned")
    (project / "main.cpp").write_text(re.search(r"```cpp\n(.*?)```", readme, flags=re.S).group(1))
    (project / "CMakeLists.txt").write_text(re.search(r"```cmake\n(.*?)```", readme, flags=re.S).group(1))
    script = f"cmake -S . -B build -DCMAKE_CXX_COMPILER={toolchain[0]} && cmake --build build"
    process = subprocess.Popen(["sh", "-c", script], cwd=project, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)  # fmt: skip
    yield process, project / "build" / "my_planner"
    if process.poll() is None:
        process.kill()
        process.wait()


@pytest.fixture(scope="module")
def plan_sphere(toolchain, planner_object, sphere_export, readme_build, tmp_path_factory) -> Path:
    """tests/cpp/plan_sphere.cpp built with the exported sphere (the README's build runs alongside)."""
    folder = tmp_path_factory.mktemp("bin")
    constraint = _start_constraint_compile(toolchain, sphere_export, CLASS_NAME, folder / "learned_constraint.o")
    return _link(toolchain, planner_object, (constraint, folder / "learned_constraint.o"), folder / "plan_sphere")


class TwoConstraintMLP:
    """A fitted-model stand-in with l = 2 (d = 3), one hidden layer: exercises the l > 1 code."""

    ambient_dim = 3
    codim = 2
    checkpoint_kind = "test-mlp"

    def __init__(self, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.layers = [(rng.normal(size=(7, 3)), rng.normal(size=7)), (rng.normal(size=(2, 7)), rng.normal(size=2))]

    def mlp_layers(self) -> list[tuple[np.ndarray, np.ndarray]]:
        return [(weight.copy(), bias.copy()) for weight, bias in self.layers]

    def value_and_jacobian(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        (W1, b1), (W2, b2) = self.layers
        hidden = np.tanh(X @ W1.T + b1)
        values = hidden @ W2.T + b2
        jacobians = np.einsum("ri,ni,ij->nrj", W2, 1.0 - hidden**2, W1)
        return values, jacobians


def _cpp_value_and_jacobian(program: Path, X: np.ndarray, codim: int) -> tuple[np.ndarray, np.ndarray]:
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in X)
    result = subprocess.run([str(program), "eval"], input=text, capture_output=True, text=True, check=True)
    numbers = np.loadtxt(result.stdout.splitlines(), ndmin=2)
    d = X.shape[1]
    assert numbers.shape == (len(X), codim + codim * d)
    return numbers[:, :codim], numbers[:, codim:].reshape(len(X), codim, d)


def _cpp_project(program: Path, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The header's project() at every row of X (N, d): (landing points (N, d), converged (N,))."""
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in X)
    result = subprocess.run([str(program), "project"], input=text, capture_output=True, text=True, check=True)
    numbers = np.loadtxt(result.stdout.splitlines(), ndmin=2)
    assert numbers.shape == (len(X), 1 + X.shape[1])
    return numbers[:, 1:], numbers[:, 0] == 1


def _python_projections(model, X: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The Python Newton projection of every row of X (N, d) with the header's default limits (OMPL's):
    batched in numpy on the model's own h, and the numba routine that LearnedConstraint runs."""
    tolerance, max_iterations = ob.CONSTRAINT_PROJECTION_TOLERANCE, ob.CONSTRAINT_PROJECTION_MAX_ITERATIONS
    batched = project_points(model.value_and_jacobian, X, tol=tolerance, max_iter=max_iterations)
    evaluator, kernels = mlp_kernels(model.mlp_layers())
    landed, statuses = X.copy(), []
    cache_x, cache_h = np.full(model.ambient_dim, np.nan), np.empty(model.codim)
    cache_J = np.empty((model.codim, model.ambient_dim))
    for x in landed:
        statuses.append(
            kernels.project(x, tolerance, max_iterations, cache_x, cache_h, cache_J, evaluator.floats, evaluator.ints)
        )
    assert set(statuses) <= {OK, NOT_CONVERGED}
    return [batched, (landed, np.array(statuses) == OK)]


def _assert_projections_equal_python(
    program: Path, model, X: np.ndarray, exact: np.ndarray | None = None
) -> np.ndarray:
    """The header's project() succeeds where the Python routine does and lands where it does; returns
    the successes, shape (N,) bool.

    The landings of the rows ``exact`` (N,) bool (default: the successes) agree to 1e-12, the others
    to a relative 1e-3: a projection that walks far through a region where h is flat (or where the
    rows of J are nearly dependent) amplifies at every step the rounding differences of h (the
    C++ exp against numba's) and of the solve (numpy's LU against Cholesky).
    """
    cpp_landed, cpp_converged = _cpp_project(program, X)
    exact = cpp_converged if exact is None else exact
    for landed, converged in _python_projections(model, X):
        np.testing.assert_array_equal(cpp_converged, converged)
        np.testing.assert_allclose(cpp_landed[exact], landed[exact], rtol=0, atol=1e-12)
        np.testing.assert_allclose(cpp_landed[~exact], landed[~exact], rtol=1e-3, atol=1e-12)
    return cpp_converged


# -- the header itself -------------------------------------------------------------------------
def test_header_weights_round_trip_bit_exactly(sphere_model, sphere_export):
    header = (sphere_export / f"{CLASS_NAME}.h").read_text()
    blocks = re.findall(r"static const double data\[(\d+)\] = \{(.*?)\};", header, flags=re.S)
    expected = [array for layer in sphere_model.mlp_layers() for array in layer]
    assert len(blocks) == len(expected)
    for (size, body), array in zip(blocks, expected):
        parsed = np.array([float(text) for text in body.replace("\n", " ").split(",")])
        assert int(size) == array.size == parsed.size
        assert np.array_equal(parsed, array.ravel()), "a weight does not parse back to the same double"
    assert f"class {CLASS_NAME} : public ompl::base::Constraint" in header
    assert "mirrors learned_constraints.newton.point.project_point" in header
    readme = (sphere_export / "README.md").read_text()
    assert "find_package(ompl REQUIRED)" in readme and f"{CLASS_NAME}.h" in readme


def test_export_reports_what_it_wrote(sphere_model_path, tmp_path, capsys):
    out = tmp_path / "new" / "folder"
    assert main(["export", str(sphere_model_path), "--out", str(out), "--class-name", "MySphere"]) == 0
    assert sorted(path.name for path in out.iterdir()) == ["MySphere.h", "README.md"]
    assert "class learned_constraints::MySphere, d=3, l=1" in capsys.readouterr().out


# -- compiled against OMPL ---------------------------------------------------------------------
def test_cpp_value_and_jacobian_equal_python(plan_sphere, sphere_model):
    X = np.random.default_rng(7).uniform(-2.0, 2.0, size=(200, 3))
    X[:50] = _sphere_points(50, seed=8)  # on the manifold too
    cpp_values, cpp_jacobians = _cpp_value_and_jacobian(plan_sphere, X, codim=1)
    values, jacobians = sphere_model.value_and_jacobian(X)
    np.testing.assert_allclose(cpp_values, values, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cpp_jacobians, jacobians, rtol=0, atol=1e-9)
    assert np.abs(jacobians).max() > 1e-2  # a comparison of zeros would prove nothing


def test_cpp_project_lands_where_the_python_newton_projection_does(plan_sphere, sphere_model):
    X = np.random.default_rng(11).uniform(-2.0, 2.0, size=(200, 3))
    X[:5] = [[20.0, 0.0, 0.0], [0.0, -30.0, 5.0], [1e-3, 2e-3, 0.0], [0.0, 0.0, 0.0], [50.0, 50.0, 50.0]]
    converged = _assert_projections_equal_python(plan_sphere, sphere_model, X)
    assert 150 <= converged.sum() < len(X)  # successes and failures both compared


def test_cpp_planner_finds_a_path_on_the_learned_sphere(plan_sphere, sphere_model):
    result = subprocess.run([str(plan_sphere), "plan", "1", "10"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "solved 1" and lines[2].startswith("states ")
    path = np.loadtxt(lines[3:], ndmin=2)
    assert path.shape == (int(lines[2].split()[1]), 3) and len(path) > 10
    learned_violation = np.abs(sphere_model.h(path)).max()
    assert learned_violation < 1e-4  # on the Python model's manifold, to OMPL's projection tolerance
    radius_error = np.abs(np.linalg.norm(path, axis=1) - 1.0)
    assert radius_error.max() < SPHERE_FIT, f"path leaves the unit sphere by {radius_error.max():.3g}"
    np.testing.assert_allclose(path[0], [0, 0, -1], atol=3e-2)
    np.testing.assert_allclose(path[-1], [0, 0, 1], atol=3e-2)
    in_ring = np.abs(path[:, 2]) < 0.1
    assert in_ring.any(), "the path must cross the ring"
    assert (np.abs(np.arctan2(path[in_ring, 1], path[in_ring, 0])) < GAP_HALF_WIDTH).all()
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).max() < 0.1  # interpolated, no jumps


def test_readme_example_builds_with_cmake_and_plans(readme_build, plan_sphere, sphere_model):
    if readme_build is None:
        _missing("cmake (to build the README's CMake snippet)")
    program = _finish(readme_build)
    result = subprocess.run([str(program)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    rows = [line.split() for line in result.stdout.splitlines()]
    path = np.array([[float(v) for v in row] for row in rows if len(row) == 3 and row[0][-1].isdigit()])
    assert len(path) > 2 and np.abs(sphere_model.h(path)).max() < 1e-4


def test_cpp_serve_answers_one_solve_per_request(plan_sphere):
    result = subprocess.run(
        [str(plan_sphere), "serve", "3", "10"], input="solve\nsolve\n", capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    answers = [line.split() for line in result.stdout.splitlines()]
    assert len(answers) == 2
    for words in answers:
        assert words[:3] == ["solved", "1", "time"] and words[4] == "cpu" and words[6] == "projections"
        assert float(words[3]) > 0 <= float(words[5]) and int(words[7]) > 0


def test_cpp_program_rejects_bad_usage(plan_sphere):
    for arguments, stdin in ((["plan", "x", "1"], ""), (["serve", "1", "1"], "go\n"), (["eval"], "1 2\n")):
        result = subprocess.run([str(plan_sphere), *arguments], input=stdin, capture_output=True, text=True)
        assert result.returncode == 2 and result.stderr.startswith("plan_sphere: "), (arguments, result.stderr)


def test_cpp_handles_several_constraints(toolchain, planner_object, two_constraint_object, tmp_path):
    model = TwoConstraintMLP()
    program = _link(toolchain, planner_object, two_constraint_object, tmp_path / "two")
    X = np.random.default_rng(3).uniform(-2.0, 2.0, size=(50, 3))
    cpp_values, cpp_jacobians = _cpp_value_and_jacobian(program, X, codim=2)
    values, jacobians = model.value_and_jacobian(X)
    np.testing.assert_allclose(cpp_values, values, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cpp_jacobians, jacobians, rtol=0, atol=1e-9)
    rng = np.random.default_rng(4)
    on_manifold, converged = project_points(model.value_and_jacobian, rng.uniform(-1.0, 1.0, size=(200, 3)), tol=1e-12)
    near = on_manifold[converged][:50] + rng.normal(scale=0.05, size=(50, 3))
    starts = np.concatenate([near, rng.uniform(-2.0, 2.0, size=(100, 3))])
    is_near = np.arange(len(starts)) < len(near)
    converged = _assert_projections_equal_python(program, model, starts, exact=is_near)
    assert converged[is_near].all() and 0 < converged[~is_near].sum() < (~is_near).sum()


# -- bad input ----------------------------------------------------------------------------------
def test_vae_cannot_be_exported(tmp_path, capsys):
    torch.set_num_threads(1)
    vae = lc.VAE(latent_dim=2, hidden_sizes=(8,), epochs=1, progress=False, seed=0).fit(_sphere_points(300, seed=2))
    vae.save(tmp_path / "vae.npz")
    out = tmp_path / "out"
    assert main(["export", str(tmp_path / "vae.npz"), "--format", "cpp", "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1
    assert "model kind 'vae' cannot be exported to C++ yet; " in error
    assert not out.exists()
    with pytest.raises(lc.InvalidOption, match="model kind 'vae' cannot be exported to C\\+\\+ yet"):
        export_cpp(vae, out)


def test_non_empty_output_folder_is_refused_and_left_alone(sphere_model_path, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["export", str(sphere_model_path), "--format", "cpp", "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "exists and is not empty" in error
    assert [path.name for path in out.iterdir()] == ["keep.txt"] and (out / "keep.txt").read_text() == "mine"


def test_empty_existing_output_folder_is_used(sphere_model, tmp_path):
    (tmp_path / "out").mkdir()
    assert export_cpp(sphere_model, tmp_path / "out", class_name="A").name == "A.h"


@pytest.mark.parametrize(
    "make_model, out_name, class_name, error, match",
    [
        (TwoConstraintMLP, "file.txt", None, lc.InvalidOption, "is a file"),
        (TwoConstraintMLP, "out", "3D", lc.InvalidOption, "not a usable C\\+\\+ identifier"),
        (TwoConstraintMLP, "out", "a__b", lc.InvalidOption, "not a usable C\\+\\+ identifier"),
        (TwoConstraintMLP, "out", "has space", lc.InvalidOption, "not a usable C\\+\\+ identifier"),
        (TwoConstraintMLP, "out", "class", lc.InvalidOption, "is a C\\+\\+ keyword"),
        (lambda: lc.ECoMaNN(), "out", None, lc.NotFitted, "not fitted"),
        (lambda: object(), "out", None, lc.InvalidOption, "model kind 'object' cannot be exported"),
    ],
)
def test_bad_input_raises_and_writes_nothing(make_model, out_name, class_name, error, match, tmp_path):
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(error, match=match):
        export_cpp(make_model(), tmp_path / out_name, class_name=class_name)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["file.txt"]


def test_inconsistent_or_broken_layers_are_refused(tmp_path):
    wrong_codim = TwoConstraintMLP()
    wrong_codim.codim = 1
    with pytest.raises(lc.DimensionMismatch, match="maps d=3 to l=2, but the model reports d=3, l=1"):
        export_cpp(wrong_codim, tmp_path / "a")
    broken = TwoConstraintMLP()
    broken.layers[1][0][0, 0] = np.nan
    with pytest.raises(lc.InvalidData, match="NaN or inf"):
        export_cpp(broken, tmp_path / "b")
    assert not any(tmp_path.iterdir())


def test_missing_model_file_exits_2(tmp_path, capsys):
    assert main(["export", str(tmp_path / "none.npz"), "--out", str(tmp_path / "out")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_unknown_format_exits_2(sphere_model_path, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["export", str(sphere_model_path), "--format", "onnx", "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    assert "invalid choice: 'onnx'" in capsys.readouterr().err
