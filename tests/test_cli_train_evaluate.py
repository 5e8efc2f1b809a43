"""`learned-constraints train` and `evaluate`: outputs, JSON, bad input exits 2, files untouched."""

import json
import re

import numpy as np
import pytest

from learned_constraints_cli.cli import main


@pytest.fixture(scope="module")
def sphere_dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data")
    path = folder / "sphere.npz"
    assert main(["dataset", "sphere", "--out", str(path), "--n", "600", "--quiet"]) == 0
    return path


@pytest.fixture(scope="module")
def trained_model(sphere_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("models") / "sphere_model.npz"
    status = main(
        [
            "train",
            "ecomann",
            "--data",
            str(sphere_dataset),
            "--out",
            str(out),
            "--epochs",
            "3",
            "--refinement-iterations",
            "0",
            "--quiet",
        ]
    )
    assert status == 0 and out.is_file()
    return out


def test_evaluate_json_reports_success_against_the_ground_truth(trained_model, sphere_dataset, capsys):
    capsys.readouterr()
    assert main(["evaluate", str(trained_model), "--data", str(sphere_dataset), "--json", "--probes", "100"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["ground_truth"] is True and result["dataset"] == "sphere"
    assert result["codim"] == 1 and result["ambient_dim"] == 3 and result["kind"] == "ecomann"
    assert 0 <= result["success_fraction"] <= 1 and result["n_probes"] == 100


@pytest.mark.parametrize("flags, box, bounds", [([], "training data", "data"), (["--no-box"], None, None)])
def test_evaluate_projects_within_the_training_box_unless_no_box(
    trained_model, sphere_dataset, capsys, flags, box, bounds
):
    import learned_constraints as lc
    from learned_constraints.data_files import read_points
    from learned_constraints.evaluation import evaluate_projection
    from problems.datasets import ground_truth_for

    capsys.readouterr()
    assert (
        main(["evaluate", str(trained_model), "--data", str(sphere_dataset), "--json", "--probes", "50", *flags]) == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["projection_box"] == box
    X, meta = read_points(sphere_dataset)
    report = evaluate_projection(lc.load(trained_model), X, ground_truth_for(meta), n_probes=50, bounds=bounds)
    assert result["converged_fraction"] == report.converged_fraction
    assert result["success_fraction"] == report.success_fraction


def test_evaluate_on_a_plain_array_reports_learned_statistics_only(trained_model, tmp_path, capsys):
    array = tmp_path / "points.npy"
    x = np.random.default_rng(0).normal(size=(200, 3))
    np.save(array, x / np.linalg.norm(x, axis=1, keepdims=True))
    capsys.readouterr()
    assert main(["evaluate", str(trained_model), "--data", str(array), "--probes", "20"]) == 0
    out = capsys.readouterr().out
    assert "no known ground truth" in out and "learned ||h||" in out


def test_training_on_a_csv_with_a_given_codim(tmp_path, capsys):
    x = np.random.default_rng(1).normal(size=(300, 3))
    csv = tmp_path / "points.csv"
    np.savetxt(csv, x / np.linalg.norm(x, axis=1, keepdims=True), delimiter=",")
    out = tmp_path / "model.npz"
    assert (
        main(
            [
                "train",
                "ecomann",
                "--data",
                str(csv),
                "--out",
                str(out),
                "--codim",
                "2",
                "--epochs",
                "1",
                "--refinement-iterations",
                "0",
                "--quiet",
            ]
        )
        == 0
    )
    assert "learned l=2" in capsys.readouterr().out


def test_training_on_a_folder_of_demonstrations_says_how_many_it_learned_from(tmp_path, capsys):
    folder = tmp_path / "demos"
    folder.mkdir()
    rng = np.random.default_rng(2)
    for i in range(4):  # four strokes along random arcs of the unit sphere, 60 configurations each
        start, end = rng.normal(size=3), rng.normal(size=3)
        stroke = start + np.linspace(0, 1, 60)[:, None] * (end - start)
        stroke /= np.linalg.norm(stroke, axis=1, keepdims=True)
        if i % 2:
            np.save(folder / f"stroke{i}.npy", stroke)
        else:
            np.savetxt(folder / f"stroke{i}.csv", stroke, delimiter=",", header="q0,q1,q2", comments="")
    out = tmp_path / "model.npz"
    capsys.readouterr()
    argv = ["train", "ecomann", "--data", str(folder), "--out", str(out), "--codim", "1", "--epochs", "1"]
    assert main([*argv, "--refinement-iterations", "0", "--mining-rounds", "0", "--quiet"]) == 0
    assert out.is_file()
    lines = capsys.readouterr().out.splitlines()
    assert "learned l=1" in lines[0] and "from 240 points" in lines[0]
    assert re.fullmatch(
        r"Learned from 240 points of 4 demonstrations \(set aside \d+ points? as off the constraint\)", lines[1]
    )


def test_hidden_widths_and_beta_reach_the_models(sphere_dataset, tmp_path):
    import learned_constraints as lc

    ecomann, vae = tmp_path / "ecomann.npz", tmp_path / "vae.npz"
    common = ["--data", str(sphere_dataset), "--epochs", "1", "--quiet"]
    assert (
        main(["train", "ecomann", "--out", str(ecomann), "--hidden", "12,7", "--refinement-iterations", "0", *common])
        == 0
    )
    assert (
        main(["train", "vae", "--out", str(vae), "--latent-dim", "2", "--hidden", "9,5", "--beta", "0.01", *common])
        == 0
    )
    assert tuple(lc.load(ecomann).hidden_sizes) == (12, 7)
    loaded = lc.load(vae)
    assert tuple(loaded.hidden_sizes) == (9, 5) and loaded.beta == 0.01


@pytest.mark.parametrize(
    "arguments, match",
    [
        (["--latent-dim", "2"], "--latent-dim is a VAE option"),
        (["--codim", "3"], "1 <= l <= d-1 = 2"),
        (["--epochs", "0"], "--epochs must be >= 1"),
        (["--refinement-iterations", "-1"], "--refinement-iterations must be >= 0"),
    ],
)
def test_bad_training_options_exit_2_and_leave_out_untouched(sphere_dataset, tmp_path, capsys, arguments, match):
    out = tmp_path / "model.npz"
    out.write_bytes(b"previous")
    status = main(["train", "ecomann", "--data", str(sphere_dataset), "--out", str(out), "--quiet", *arguments])
    assert status == 2
    error = capsys.readouterr().err
    assert len(error.strip().splitlines()) == 1 and match in error
    assert out.read_bytes() == b"previous"


def test_bad_data_exits_2_and_leaves_out_untouched(tmp_path, capsys):
    data = tmp_path / "bad.npy"
    bad = np.ones((50, 3))
    bad[7, 1] = np.nan
    np.save(data, bad)
    out = tmp_path / "model.npz"
    out.write_bytes(b"previous")
    assert main(["train", "ecomann", "--data", str(data), "--out", str(out), "--quiet"]) == 2
    assert "NaN or inf" in capsys.readouterr().err
    assert out.read_bytes() == b"previous"


def test_unknown_kind_and_missing_files_exit_2(sphere_dataset, tmp_path, capsys):
    assert main(["train", "gan", "--data", str(sphere_dataset), "--out", str(tmp_path / "m.npz")]) == 2
    assert "Unknown model kind 'gan'. Available: ecomann" in capsys.readouterr().err
    assert main(["train", "ecomann", "--data", str(tmp_path / "none.npz"), "--out", str(tmp_path / "m.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "m.npz").exists()


def test_evaluate_refuses_a_corrupt_model(sphere_dataset, tmp_path, capsys):
    model = tmp_path / "corrupt.npz"
    model.write_bytes(b"not a zip file")
    assert main(["evaluate", str(model), "--data", str(sphere_dataset)]) == 2
    error = capsys.readouterr().err
    assert len(error.strip().splitlines()) == 1 and "corrupt" in error
