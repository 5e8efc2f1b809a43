"""Where training runs: ``device=`` on ECoMaNN and ``--device`` on ``train``; the fitted model is a CPU model."""

import numpy as np
import pytest
import torch

import learned_constraints as lc
from learned_constraints import InvalidOption
from learned_constraints.training import resolve_device
from learned_constraints_cli.cli import main

HAS_CUDA = torch.cuda.is_available()


def sphere_points(n, seed=0):
    x = np.random.default_rng(seed).normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def small_model(**options):
    return lc.ECoMaNN(codim=1, epochs=2, mining_rounds=1, refinement_iterations=2, progress=False, **options)


def test_auto_takes_a_gpu_only_where_there_is_one():
    assert resolve_device("auto") == torch.device("cuda" if HAS_CUDA else "cpu")
    assert resolve_device("cpu") == torch.device("cpu")


def test_unknown_devices_are_refused_with_the_valid_ones():
    with pytest.raises(InvalidOption, match="device must be one of cpu, cuda, auto; got 'gpu'"):
        small_model(device="gpu").fit(sphere_points(100))


@pytest.mark.skipif(HAS_CUDA, reason="this machine has a GPU")
def test_cuda_without_a_gpu_says_what_to_use_instead():
    with pytest.raises(InvalidOption, match="torch sees no CUDA GPU here.*device='cpu'"):
        small_model(device="cuda").fit(sphere_points(100))


@pytest.mark.skipif(HAS_CUDA, reason="auto trains on the GPU here")
def test_auto_on_a_cpu_machine_gives_the_cpu_model():
    X = sphere_points(300)
    np.testing.assert_array_equal(small_model(device="auto").fit(X).h(X), small_model().fit(X).h(X))


@pytest.mark.skipif(not HAS_CUDA, reason="needs a CUDA GPU")
def test_a_model_trained_on_the_gpu_is_a_cpu_model_that_plans(tmp_path):
    X = sphere_points(2000)
    model = lc.ECoMaNN(codim=1, epochs=6, progress=False, device="cuda").fit(X)
    assert all(p.device.type == "cpu" and p.dtype == torch.float64 for p in model.network_.parameters())
    model.save(tmp_path / "m.npz")
    loaded = lc.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(loaded.h(X), model.h(X))
    assert np.median(np.abs(model.h(X))) < 0.05
    x = np.array([0.6, 0.7, 0.2])
    assert lc.LearnedConstraint(loaded).project(x)
    assert abs(np.linalg.norm(x) - 1.0) < 0.05


def test_the_command_line_takes_a_device(tmp_path, capsys):
    data = tmp_path / "sphere.npy"
    np.save(data, sphere_points(100))
    arguments = ["train", "vae", "--data", str(data), "--out", str(tmp_path / "m.npz"), "--latent-dim", "2"]
    assert main(arguments + ["--device", "auto"]) == 2
    assert "--device is an ECoMaNN option for now" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "ecomann", "--data", str(data), "--out", str(tmp_path / "m.npz"), "--device", "tpu"])
    assert "invalid choice: 'tpu'" in capsys.readouterr().err
