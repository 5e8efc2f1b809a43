"""The numba kernels: value and Jacobian equal torch autograd, the cache and its key, Newton, status codes."""

import importlib
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from numba.core.dispatcher import Dispatcher

from learned_constraints import DimensionMismatch, InvalidData
from learned_constraints.compiled_kinematics import evaluate_point
from learned_constraints.constraint import compiled_mlp
from learned_constraints.constraint.compiled_mlp import (
    JITTED_CODE_DEPENDENCIES,
    KERNEL_CACHE_VARIABLE,
    NONFINITE_INPUT,
    NOT_CONVERGED,
    OK,
    WRONG_SHAPE,
    _mlp_module_source,
    check_mlp_layers,
    jitted_source_digests,
    mlp_kernels,
)
from learned_constraints.kinematic_features import HINGE, KinematicFeatures
from learned_constraints.newton.point import project_point


def random_layers(sizes, seed):
    """A random tanh MLP whose zero set passes through the origin."""
    rng = np.random.default_rng(seed)
    layers = [
        (rng.standard_normal((n_out, n_in)) / np.sqrt(n_in), 0.3 * rng.standard_normal(n_out))
        for n_in, n_out in zip(sizes[:-1], sizes[1:])
    ]
    h_at_origin = torch_value_and_jacobian(layers, np.zeros(sizes[0]))[0]
    layers[-1] = (layers[-1][0], layers[-1][1] - h_at_origin)
    return layers


def torch_value_and_jacobian(layers, x):
    def network(q):
        for weight, bias in layers[:-1]:
            q = torch.tanh(torch.from_numpy(weight) @ q + torch.from_numpy(bias))
        return torch.from_numpy(layers[-1][0]) @ q + torch.from_numpy(layers[-1][1])

    q = torch.tensor(x)
    return network(q).detach().numpy(), torch.autograd.functional.jacobian(network, q).numpy()


def buffers(evaluator):
    """An empty one-point cache, and the model's packed arrays: the kernels' last arguments."""
    d, l = evaluator.ambient_dim, evaluator.codim
    return np.full(d, np.nan), np.zeros(l), np.zeros((l, d)), evaluator.floats, evaluator.ints


def readonly(x):
    x = np.array(x, dtype=np.float64)
    x.flags.writeable = False
    return x


@pytest.fixture(scope="module", params=[(3, 9, 7, 1), (5, 8, 6, 2)], ids=["l=1", "l=2"])
def network(request):
    layers = random_layers(request.param, seed=len(request.param) + request.param[0])
    evaluator, kernels = mlp_kernels(layers)
    return layers, evaluator, kernels


def test_kernels_equal_torch_autograd(network):
    layers, evaluator, kernels = network
    rng = np.random.default_rng(1)
    d, l = evaluator.ambient_dim, evaluator.codim
    for x in 3.0 * rng.standard_normal((20, d)):
        h, J = np.empty(l), np.empty((l, d))
        assert kernels.function(x, h, *buffers(evaluator)) == OK
        assert kernels.jacobian(x, J, *buffers(evaluator)) == OK
        h_ref, J_ref = torch_value_and_jacobian(layers, x)
        np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)


def test_kernels_write_ompl_buffers_in_place_and_cache(network):
    layers, evaluator, kernels = network
    d, l = evaluator.ambient_dim, evaluator.codim
    cache = buffers(evaluator)
    rng = np.random.default_rng(2)
    x1, x2 = readonly(rng.standard_normal(d)), readonly(rng.standard_normal(d))
    out = np.full(l, np.nan)
    jacobian_out = np.full((l, d), np.nan, order="F")  # OMPL's Jacobian buffer is column-major
    assert kernels.function(x1, out, *cache) == OK
    assert kernels.jacobian(x1, jacobian_out, *cache) == OK  # served from the cache
    h_ref, J_ref = torch_value_and_jacobian(layers, x1)
    np.testing.assert_allclose(out, h_ref, atol=1e-12)
    np.testing.assert_allclose(jacobian_out, J_ref, atol=1e-12)
    # A Jacobian at another point than the cached one must be recomputed, not served stale.
    assert kernels.jacobian(x2, jacobian_out, *cache) == OK
    np.testing.assert_allclose(jacobian_out, torch_value_and_jacobian(layers, x2)[1], atol=1e-12)
    # A row slice of a bigger F-ordered buffer (how a stacking constraint passes it) works too.
    stacked = np.zeros((l + 1, d), order="F")
    assert kernels.jacobian(x1, stacked[1:], *cache) == OK
    np.testing.assert_allclose(stacked[1:], J_ref, atol=1e-12)
    np.testing.assert_array_equal(stacked[0], 0.0)


def test_project_reaches_zero_set_and_first_step_is_min_norm(network):
    layers, evaluator, kernels = network
    d = evaluator.ambient_dim
    rng = np.random.default_rng(3)
    converged = 0
    for _ in range(20):
        x = 0.5 * rng.standard_normal(d)
        status = kernels.project(x, 1e-10, 100, *buffers(evaluator))
        assert status in (OK, NOT_CONVERGED)
        if status == OK:
            converged += 1
            assert np.linalg.norm(torch_value_and_jacobian(layers, x)[0]) < 1e-10
    assert converged >= 15
    x0 = rng.standard_normal(d)
    h, J = torch_value_and_jacobian(layers, x0)
    x = x0.copy()
    kernels.project(x, 1e-300, 1, *buffers(evaluator))
    np.testing.assert_allclose(x, x0 - np.linalg.pinv(J) @ h, atol=1e-9)


def test_status_codes_for_nan_and_wrong_shapes(network):
    _, evaluator, kernels = network
    d, l = evaluator.ambient_dim, evaluator.codim
    cache = buffers(evaluator)
    bad = np.zeros(d)
    bad[-1] = np.nan
    assert kernels.function(readonly(bad), np.zeros(l), *cache) == NONFINITE_INPUT
    assert kernels.project(bad.copy(), 1e-6, 10, *cache) == NONFINITE_INPUT
    assert kernels.function(readonly(np.zeros(d + 1)), np.zeros(l), *cache) == WRONG_SHAPE
    assert kernels.jacobian(readonly(np.zeros(d)), np.zeros((l, d + 1)), *cache) == WRONG_SHAPE
    assert kernels.project(np.zeros(d - 1), 1e-6, 10, *cache) == WRONG_SHAPE


def test_project_without_a_usable_step_stops_and_keeps_x():
    layers = random_layers((2, 4, 1), seed=0)
    layers[0] = (np.zeros((4, 2)), np.zeros(4))  # h is the constant b_2 + 0: J = 0 everywhere
    layers[1] = (layers[1][0], np.array([0.5]))
    evaluator, kernels = mlp_kernels(layers)
    x = np.array([0.2, -0.1])
    assert kernels.project(x, 1e-6, 50, *buffers(evaluator)) == NOT_CONVERGED
    np.testing.assert_array_equal(x, [0.2, -0.1])


def test_every_network_shares_the_kernels_and_carries_its_own_weights(network):
    layers, evaluator, kernels = network
    same = mlp_kernels([(w.copy(), b.copy()) for w, b in layers])[0]
    np.testing.assert_array_equal(same.floats, evaluator.floats)
    np.testing.assert_array_equal(same.ints, evaluator.ints)
    other_layers = random_layers((4, 6, 5, 3, 2), seed=11)
    other, other_kernels = mlp_kernels(other_layers)
    assert other_kernels is kernels
    x = np.linspace(-0.5, 0.5, 4)
    h, J = np.empty(2), np.empty((2, 4))
    assert other_kernels.jacobian(x, J, *buffers(other)) == OK
    assert other_kernels.function(x, h, *buffers(other)) == OK
    h_ref, J_ref = torch_value_and_jacobian(other_layers, x)
    np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "layers, error, match",
    [
        ([], InvalidData, "at least one layer"),
        ([(np.zeros(3), np.zeros(3))], InvalidData, r"expected W of shape \(out, in\)"),
        ([(np.zeros((4, 3)), np.zeros(3))], InvalidData, "b of shape"),
        ([(np.zeros((4, 3)), np.zeros(4)), (np.zeros((1, 5)), np.zeros(1))], DimensionMismatch, "takes 5 inputs"),
        ([(np.full((1, 3), np.nan), np.zeros(1))], InvalidData, "NaN or inf weights"),
    ],
)
def test_bad_layers_raise(layers, error, match):
    with pytest.raises(error, match=match):
        check_mlp_layers(layers)
    with pytest.raises(error, match=match):
        mlp_kernels(layers)


_PROBE_NETWORK = """
import numpy as np
def probe_network(seed, width):
    rng = np.random.default_rng(seed)
    return [(rng.standard_normal((width, 3)), rng.standard_normal(width)),
            (rng.standard_normal((1, width)), rng.standard_normal(1))]
"""
_CACHE_PROBE = (
    _PROBE_NETWORK
    + """
import sys
import warnings
from learned_constraints.constraint.compiled_mlp import mlp_kernels
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    evaluator, kernels = mlp_kernels(probe_network(int(sys.argv[1]), int(sys.argv[2])))
x, h = np.array([0.1, 0.2, 0.3]), np.zeros(1)
cache = np.full(3, np.nan), np.zeros(1), np.zeros((1, 3))
assert kernels.function(x, h, *cache, evaluator.floats, evaluator.ints) == 0
ahead_of_time = not hasattr(kernels.function, "py_func")  # an extension's function, not a dispatcher
# numba imports its implementation library when it compiles, or loads compiled code from its cache
started_numba = "numba.np.arraymath" in sys.modules
print(repr(float(h[0])), ahead_of_time, started_numba, len(caught))
"""
)


def _probe(folder, seed=7, width=6, **environment) -> subprocess.Popen:
    """A process printing h at one point of a random network; whether its kernels came from an
    extension module, whether it started numba's compiler, and how many warnings it saw."""
    environment = {**os.environ, KERNEL_CACHE_VARIABLE: str(folder), **environment}
    command = [sys.executable, "-c", _CACHE_PROBE, str(seed), str(width)]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment)


def _outcome(probe: subprocess.Popen) -> tuple[float, bool, bool, int]:
    output, errors = probe.communicate(timeout=300)
    assert probe.returncode == 0, errors
    value, ahead_of_time, started_numba, warned = output.split()
    return float(value), ahead_of_time == "True", started_numba == "True", int(warned)


def test_kernels_are_built_once_and_imported_by_later_processes_for_any_network_without_starting_numba(tmp_path):
    first, second = (_outcome(probe) for probe in [_probe(tmp_path, seed) for seed in (7, 8)])  # at once
    assert first[1] and second[1]  # both call the extension's kernels
    assert sorted([first[2], second[2]]) == [False, True]  # one built them, the other waited and imported
    value, ahead_of_time, started_numba, _ = _outcome(_probe(tmp_path, seed=9, width=9))  # a new network
    assert ahead_of_time and not started_numba
    assert len({first[0], second[0], value}) == 3  # each network its own weights
    again = _outcome(_probe(tmp_path))
    assert again[0] == first[0] and not again[2]


def test_an_unwritable_cache_folder_compiles_in_memory(tmp_path):
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")
    value, ahead_of_time, _, _ = _outcome(_probe(blocker / "cache"))
    assert np.isfinite(value) and not ahead_of_time


def test_without_a_c_compiler_the_kernels_run_through_numba_with_a_warning_and_give_the_same_values(tmp_path):
    value, ahead_of_time, started_numba, warned = _outcome(_probe(tmp_path, CC=str(tmp_path / "no-compiler")))
    assert (ahead_of_time, started_numba, warned) == (False, True, 1)
    namespace: dict = {}
    exec(_PROBE_NETWORK, namespace)
    evaluator, kernels = mlp_kernels(namespace["probe_network"](7, 6))  # this machine's extension
    h = np.zeros(1)
    cache = np.full(3, np.nan), np.zeros(1), np.zeros((1, 3))
    assert kernels.function(np.array([0.1, 0.2, 0.3]), h, *cache, evaluator.floats, evaluator.ints) == OK
    assert float(h[0]) == value


@pytest.fixture(scope="module")
def one_hinge_features():
    """phi(q) = the pose of a site 0.5 m out on an arm turning about z by q_0: no MJCF needed."""
    arrays = {
        "step_kind": [HINGE], "step_rotation": [np.eye(3)], "step_translation": [np.zeros(3)],
        "step_axis": [[0.0, 0.0, 1.0]], "step_joint": [0], "step_offset": [0.0], "site_step_start": [0, 1],
        "base_rotation": [np.eye(3)], "base_position": [[0.5, 0.0, 0.0]],
    }  # fmt: skip
    return KinematicFeatures(arrays, ["q0"], ["tip"])


def test_the_jitted_code_a_kernel_calls_is_found_across_modules():
    assert set(jitted_source_digests([project_point])) == {"learned_constraints.newton.point"}
    assert set(jitted_source_digests([evaluate_point])) == {"learned_constraints.compiled_kinematics"}


@pytest.mark.parametrize("module", sorted(JITTED_CODE_DEPENDENCIES))
def test_the_dependency_table_lists_every_module_whose_jitted_code_a_kernel_module_calls(module):
    """Every jitted function of the module's calls into jitted code of the modules the table lists."""
    imported = importlib.import_module(module)
    jitted = [value for value in vars(imported).values() if isinstance(value, Dispatcher)]
    jitted = [function for function in jitted if function.py_func.__module__ == module]
    assert jitted
    assert set(jitted_source_digests(jitted)) <= {module, *JITTED_CODE_DEPENDENCIES[module]}


@pytest.mark.parametrize("edited", ["learned_constraints.newton.point", "learned_constraints.kinematic_features"])
@pytest.mark.parametrize("with_features", [False, True], ids=["mlp", "features"])
def test_a_kernel_module_changes_with_the_source_of_the_code_it_calls(
    monkeypatch, one_hinge_features, edited, with_features
):
    features = one_hinge_features if with_features else None
    before = _mlp_module_source(features)
    read_digest = compiled_mlp._source_digest
    monkeypatch.setattr(compiled_mlp, "_source_digest", lambda name: read_digest(name) + "edited" * (name == edited))
    changed = _mlp_module_source(features) != before
    # The module's file name and numba's cache are keyed by its source: a new source is compiled afresh.
    assert changed == (with_features or edited == "learned_constraints.newton.point")
