"""Bad input across every entry point: the CLI exits 2 with one line, the API raises a documented type.

A matrix of entry points x cases (missing, empty, truncated and foreign files; wrong shapes; NaN
and inf; duplicated and too few points; absurd options; unwritable outputs), plus: a failed
command leaves an existing output file byte-identical. The CLI runs in-process through
``learned_constraints_cli.cli.main``. ``test_zz_case_counts`` prints how many cases each entry point has.
"""

from __future__ import annotations

import collections
import json
import pickle
import re
import warnings

import numpy as np
import pytest
import torch

import learned_constraints as lc
from learned_constraints.data_files import read_points, write_dataset
from learned_constraints.exceptions import (
    CheckpointError,
    DimensionMismatch,
    InvalidData,
    InvalidOption,
    LearnedConstraintsError,
    NotFitted,
    UnknownName,
)
from learned_constraints_cli.cli import main

torch.set_num_threads(1)

CASES: collections.Counter = collections.Counter()

SIDE_EFFECT = "pickle_ran.txt"


class _Exploit:
    """Unpickling this writes a file: proof that a loader executed code from the file."""

    def __init__(self, target: str) -> None:
        self.target = target

    def __reduce__(self):
        return (open, (self.target, "w"))


def _sphere_points(n: int, seed: int, d: int = 3) -> np.ndarray:
    x = np.random.default_rng(seed).normal(size=(n, d))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Every bad (and a few good) input files, keyed by name."""
    root = tmp_path_factory.mktemp("bad_inputs")
    paths = {}
    paths["root"] = root
    good = root / "sphere.npz"
    assert main(["dataset", "sphere", "--out", str(good), "--n", "80", "--quiet"]) == 0
    paths["dataset"] = good
    paths["missing"] = root / "no_such_file.npz"
    (root / "empty.npz").write_bytes(b"")
    paths["empty"] = root / "empty.npz"
    raw = good.read_bytes()
    (root / "truncated.npz").write_bytes(raw[: len(raw) // 2])
    paths["truncated"] = root / "truncated.npz"
    np.savez(root / "foreign.npz", weights=np.ones((3, 3)))
    paths["foreign"] = root / "foreign.npz"
    (root / "text.npy").write_text("these are not numbers\n1,2,3\n")
    paths["text_npy"] = root / "text.npy"
    np.save(root / "pickled.npy", np.array([_Exploit(str(root / SIDE_EFFECT))], dtype=object), allow_pickle=True)
    paths["pickle_npy"] = root / "pickled.npy"
    with open(root / "pickled.npz", "wb") as handle:
        pickle.dump(_Exploit(str(root / SIDE_EFFECT)), handle)
    paths["pickle_npz"] = root / "pickled.npz"
    (root / "points.txt").write_text("1 2 3\n")
    paths["unknown_ext"] = root / "points.txt"
    arrays = {
        "one_d": np.linspace(0, 1, 30),
        "three_d": np.zeros((20, 3, 2)),
        "nan": np.where(np.arange(60)[:, None] == 7, np.nan, _sphere_points(60, 1)),
        "inf": np.where(np.arange(60)[:, None] == 3, np.inf, _sphere_points(60, 2)),
        "identical": np.tile([[0.0, 0.0, 1.0]], (60, 1)),
        "too_few": _sphere_points(5, 3),
        "zero_rows": np.zeros((0, 3)),
        "one_column": np.linspace(0, 1, 40)[:, None],
        "d4": _sphere_points(60, 4, d=4),
    }
    for name, array in arrays.items():
        np.save(root / f"{name}.npy", array)
        paths[name] = root / f"{name}.npy"
    np.savetxt(root / "inf.csv", arrays["inf"], delimiter=",")
    paths["inf_csv"] = root / "inf.csv"
    (root / "ragged.csv").write_text("1,2,3\n4,5\n")
    paths["ragged_csv"] = root / "ragged.csv"
    (root / "words.csv").write_text("x,y,z\na,b,c\n")
    paths["words_csv"] = root / "words.csv"
    (root / "empty.csv").write_text("")
    paths["empty_csv"] = root / "empty.csv"
    np.save(root / "complex.npy", _sphere_points(60, 7) + 1j)
    paths["complex"] = root / "complex.npy"
    np.savez(root / "list_meta.npz", q=_sphere_points(60, 8), meta=np.array("[1, 2]"))
    paths["list_meta"] = root / "list_meta.npz"
    meta = {"name": "orient", "ambient_dim": 6, "codim": 2, "kind": "equality", "seed": 0}
    np.savez(root / "meta_d6.npz", q=_sphere_points(60, 9), meta=np.array(json.dumps(meta)))
    paths["meta_d6"] = root / "meta_d6.npz"
    duplicated = np.repeat(_sphere_points(40, 5), 2, axis=0)
    np.save(root / "duplicated.npy", duplicated)
    paths["duplicated"] = root / "duplicated.npy"
    _demonstration_files(root, paths)
    return paths


def _demonstration_files(root, paths):
    """Bad sets of recorded demonstrations: folders of .npy/.csv files, .npz archives, id-column .csv."""
    for name, arrays in {
        "demos_ragged": {"a.npy": _sphere_points(20, 1, d=7), "b.npy": _sphere_points(20, 2, d=6)},
        "demos_nan": {
            "a.npy": _sphere_points(20, 1),
            "b.npy": np.where(np.arange(20)[:, None] == 5, np.nan, _sphere_points(20, 2)),
        },
        "demos_empty": {},
    }.items():
        folder = root / name
        folder.mkdir()
        for file, array in arrays.items():
            np.save(folder / file, array)
        paths[name] = folder
    (root / "demos_no_arrays").mkdir()
    (root / "demos_no_arrays" / "notes.txt").write_text("recorded on Tuesday\n")
    paths["demos_no_arrays"] = root / "demos_no_arrays"
    np.savez(root / "demos_one_point.npz", a=_sphere_points(20, 1), tap=_sphere_points(1, 2))
    paths["demos_one_point"] = root / "demos_one_point.npz"
    np.savez(root / "demos_object.npz", a=_sphere_points(20, 1), b=np.array([_Exploit(str(root / SIDE_EFFECT))]))
    paths["demos_object"] = root / "demos_object.npz"
    (root / "demos_ids.csv").write_text("demonstration,q0,q1,q2\na,0,0,1\na,0,1,0\nb,1,0,0\nb,0,0,inf\n")
    paths["demos_ids_inf"] = root / "demos_ids.csv"


@pytest.fixture(scope="module")
def model_file(files):
    """A tiny trained ECoMaNN (d=3, l=1) on the sphere dataset."""
    out = files["root"] / "ecomann.npz"
    assert (
        main(
            [
                "train",
                "ecomann",
                "--data",
                str(files["dataset"]),
                "--out",
                str(out),
                "--epochs",
                "1",
                "--refinement-iterations",
                "0",
                "--quiet",
            ]
        )
        == 0
    )
    return out


@pytest.fixture(scope="module")
def model(model_file):
    return lc.load(model_file)


@pytest.fixture(scope="module")
def vae_file(files):
    out = files["root"] / "vae.npz"
    vae = lc.VAE(latent_dim=2, epochs=1, foot_steps=0, progress=False).fit(_sphere_points(80, 6))
    vae.save(out)
    return out


def _file(files, model_file, vae_file, token):
    """Resolve '@name' tokens in an argument list to fixture paths."""
    if not isinstance(token, str) or not token.startswith("@"):
        return token
    name = token[1:]
    if name == "model":
        return str(model_file)
    if name == "vae":
        return str(vae_file)
    if name.startswith("new:"):  # a path under the temporary folder that does not exist yet
        return str(files["root"] / name[4:])
    return str(files[name])


def _expect_cli_error(argv, capsys, match):
    """Run the CLI, expect exit 2, one line on stderr matching ``match``, no traceback."""
    capsys.readouterr()
    with warnings.catch_warnings(record=True) as caught:  # a warning would be more lines on a real stderr
        warnings.simplefilter("always")
        try:
            status = main(argv)
        except SystemExit as stop:  # argparse usage errors
            status = stop.code
    captured = capsys.readouterr()
    hidden = (ResourceWarning, DeprecationWarning, PendingDeprecationWarning, ImportWarning)  # off by default
    shown = [str(w.message) for w in caught if not issubclass(w.category, hidden)]
    assert not shown, f"warnings on stderr besides the error: {shown}"
    err = captured.err.strip()
    assert status == 2, f"exit {status}; stderr: {captured.err!r}"
    assert "Traceback" not in captured.err
    assert len(err.splitlines()) == 1, f"expected one line on stderr, got: {captured.err!r}"
    assert re.search(match, err), f"{match!r} not in {err!r}"
    return err


# -- CLI matrix --------------------------------------------------------------------------------------

CLI_CASES = [
    # dataset
    (
        "dataset",
        ["dataset", "no-such-dataset", "--out", "@new:a.npz"],
        r"Unknown dataset 'no-such-dataset'\. Available",
    ),
    ("dataset", ["dataset", "sphere", "--out", "@new:a.npz", "--n", "0"], r"--n must be >= 1, got 0"),
    ("dataset", ["dataset", "sphere", "--out", "@new:a.npz", "--n", "-5"], r"--n must be >= 1"),
    ("dataset", ["dataset", "sphere", "--out", "@new:a.npz", "--n", "ten"], r"invalid int value: 'ten'"),
    ("dataset", ["dataset", "sphere", "--out", "@new:a.npz", "--seed", "-1"], r"--seed must be a non-negative"),
    ("dataset", ["dataset", "sphere", "--out", "@new:a.npz", "--seed", "1.5"], r"invalid int value: '1\.5'"),
    (
        "dataset",
        ["dataset", "sphere", "--out", "@new:no_folder/a.npz", "--n", "10"],
        r"Output folder .* does not exist",
    ),
    ("dataset", ["dataset", "sphere", "--out", "@root", "--n", "10"], r"is a folder; give a file name"),
    ("dataset", ["dataset", "sphere"], r"the following arguments are required: --out"),
    # train: data files
    ("train", ["train", "ecomann", "--data", "@missing", "--out", "@new:m.npz"], r"does not exist\. Generate one"),
    (
        "train",
        ["train", "ecomann", "--data", "@empty", "--out", "@new:m.npz"],
        r"Cannot read data file .*corrupt or truncated",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@truncated", "--out", "@new:m.npz"],
        r"Cannot read data file .*corrupt or truncated",
    ),
    (  # an .npz without q is a set of demonstrations: here one of 3 points
        "train",
        ["train", "ecomann", "--data", "@foreign", "--out", "@new:m.npz"],
        r"3 points.*needs at least",
    ),
    ("train", ["train", "ecomann", "--data", "@text_npy", "--out", "@new:m.npz"], r"Cannot read data file"),
    ("train", ["train", "ecomann", "--data", "@pickle_npy", "--out", "@new:m.npz"], r"Cannot read data file"),
    ("train", ["train", "ecomann", "--data", "@pickle_npz", "--out", "@new:m.npz"], r"Cannot read data file"),
    ("train", ["train", "ecomann", "--data", "@unknown_ext", "--out", "@new:m.npz"], r"unknown extension '\.txt'"),
    ("train", ["train", "ecomann", "--data", "@ragged_csv", "--out", "@new:m.npz"], r"Cannot read data file"),
    ("train", ["train", "ecomann", "--data", "@words_csv", "--out", "@new:m.npz"], r"Cannot read data file"),
    ("train", ["train", "ecomann", "--data", "@empty_csv", "--out", "@new:m.npz"], r"0 points|Cannot read|2-D"),
    # train: data contents
    ("train", ["train", "ecomann", "--data", "@one_d", "--out", "@new:m.npz"], r"must be 2-D with shape \(N, d\)"),
    ("train", ["train", "ecomann", "--data", "@three_d", "--out", "@new:m.npz"], r"must be 2-D with shape \(N, d\)"),
    (
        "train",
        ["train", "ecomann", "--data", "@nan", "--out", "@new:m.npz"],
        r"NaN or inf in 1 row\(s\) \(first: row 7\)",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@inf_csv", "--out", "@new:m.npz"],
        r"NaN or inf in 1 row\(s\) \(first: row 3\)",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@identical", "--out", "@new:m.npz", "--epochs", "1"],
        r"[Aa]ll points .* equal",
    ),
    ("train", ["train", "ecomann", "--data", "@too_few", "--out", "@new:m.npz"], r"5 points.*needs at least 11"),
    ("train", ["train", "ecomann", "--data", "@zero_rows", "--out", "@new:m.npz"], r"0 points"),
    (
        "train",
        ["train", "ecomann", "--data", "@one_column", "--out", "@new:m.npz"],
        r"d=1; learning a constraint needs d >= 2",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@complex", "--out", "@new:m.npz"],
        r"is complex; configurations must be real",
    ),
    ("train", ["train", "ecomann", "--data", "@list_meta", "--out", "@new:m.npz"], r"'meta' that is not a JSON object"),
    (
        "train",
        ["train", "ecomann", "--data", "@meta_d6", "--out", "@new:m.npz"],
        r"metadata says d=6 but q has 3 columns",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@model", "--out", "@new:m.npz"],
        r"is a learned-constraints model, not data",
    ),
    # train: recorded demonstrations
    (
        "train",
        ["train", "ecomann", "--data", "@demos_ragged", "--out", "@new:m.npz"],
        r"Demonstration 'b\.npy' in .* has 6 columns, the others 7",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@demos_nan", "--out", "@new:m.npz"],
        r"Demonstration 'b\.npy' in .* NaN or inf in 1 row\(s\) \(first: row 5\)",
    ),
    ("train", ["train", "ecomann", "--data", "@demos_empty", "--out", "@new:m.npz"], r"Folder .* is empty"),
    (
        "train",
        ["train", "ecomann", "--data", "@demos_no_arrays", "--out", "@new:m.npz"],
        r"Folder .* has no \.npy or \.csv files \(it holds notes\.txt\)",
    ),
    (
        "train",
        ["train", "vae", "--data", "@demos_one_point", "--out", "@new:m.npz", "--latent-dim", "2"],
        r"Demonstration 'tap' in .* has 1 point\(s\); a demonstration is a sequence of at least 2",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@demos_object", "--out", "@new:m.npz"],
        r"Demonstration 'b' in .* is an object array, which is never loaded",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@demos_ids_inf", "--out", "@new:m.npz"],
        r"NaN or inf in 1 row\(s\) \(first: line 5, demonstration 'b'\)",
    ),
    ("train", ["train", "vae", "--data", "@nan", "--out", "@new:m.npz", "--latent-dim", "2"], r"NaN or inf"),
    ("train", ["train", "vae", "--data", "@one_d", "--out", "@new:m.npz", "--latent-dim", "2"], r"must be 2-D"),
    # train: options
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--codim", "0"],
        r"--codim must be >= 1, got 0",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--codim", "-2"],
        r"--codim must be >= 1",
    ),
    ("train", ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--codim", "3"], r"1 <= l <= d-1 = 2"),
    ("train", ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--codim", "7"], r"1 <= l <= d-1 = 2"),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--epochs", "0"],
        r"--epochs must be >= 1",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--epochs", "-3"],
        r"--epochs must be >= 1",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--seed", "-1"],
        r"--seed must be a non-negative",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--seed", "abc"],
        r"invalid int value: 'abc'",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--latent-dim", "2"],
        r"--latent-dim is a VAE option",
    ),
    ("train", ["train", "vae", "--data", "@dataset", "--out", "@new:m.npz"], r"needs --latent-dim M"),
    ("train", ["train", "vae", "--data", "@dataset", "--out", "@new:m.npz", "--latent-dim", "3"], r"latent_dim"),
    (
        "train",
        ["train", "vae", "--data", "@dataset", "--out", "@new:m.npz", "--latent-dim", "5"],
        r"latent_dim=5 exceeds",
    ),
    (
        "train",
        ["train", "vae", "--data", "@dataset", "--out", "@new:m.npz", "--latent-dim", "0"],
        r"--latent-dim must be >= 1",
    ),
    (
        "train",
        ["train", "vae", "--data", "@dataset", "--out", "@new:m.npz", "--codim", "1"],
        r"--codim is an ECoMaNN option",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--hidden", "64,0"],
        r"--hidden: hidden layer widths must be integers >= 1 .*got '64,0'",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--hidden", "wide"],
        r"--hidden: hidden layer widths must be integers >= 1 .*got 'wide'",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:m.npz", "--beta", "0.1"],
        r"--beta is the VAE's KL weight",
    ),
    (
        "train",
        ["train", "vae", "--data", "@dataset", "--out", "@new:m.npz", "--latent-dim", "2", "--beta", "-1"],
        r"--beta must be a finite number >= 0",
    ),
    (
        "train",
        ["train", "svm", "--data", "@dataset", "--out", "@new:m.npz"],
        r"Unknown model kind 'svm'\. Available: ecomann, vae",
    ),
    (
        "train",
        ["train", "ecomann", "--data", "@dataset", "--out", "@new:no_folder/m.npz"],
        r"Output folder .* does not exist",
    ),
    ("train", ["train", "ecomann", "--data", "@dataset", "--out", "@root"], r"is a folder"),
    ("train", ["train", "ecomann", "--out", "@new:m.npz"], r"required: --data"),
    # evaluate
    ("evaluate", ["evaluate", "@missing", "--data", "@dataset"], r"Model file .* does not exist\. Train one"),
    ("evaluate", ["evaluate", "@empty", "--data", "@dataset"], r"Cannot read model file .*corrupt, truncated"),
    ("evaluate", ["evaluate", "@truncated", "--data", "@dataset"], r"corrupt|not a learned-constraints model"),
    ("evaluate", ["evaluate", "@foreign", "--data", "@dataset"], r"not a learned-constraints model \(no metadata\)"),
    ("evaluate", ["evaluate", "@dataset", "--data", "@dataset"], r"not a learned-constraints model \(format None"),
    ("evaluate", ["evaluate", "@text_npy", "--data", "@dataset"], r"Cannot read model file"),
    ("evaluate", ["evaluate", "@pickle_npz", "--data", "@dataset"], r"Cannot read model file"),
    (
        "evaluate",
        ["evaluate", "@pickle_npy", "--data", "@dataset"],
        r"Cannot read model file|not a learned-constraints model",
    ),
    ("evaluate", ["evaluate", "@model", "--data", "@missing"], r"Data file .* does not exist"),
    ("evaluate", ["evaluate", "@model", "--data", "@truncated"], r"Cannot read data file"),
    ("evaluate", ["evaluate", "@model", "--data", "@foreign"], r"has no array 'q'"),
    ("evaluate", ["evaluate", "@model", "--data", "@one_d"], r"must be 2-D"),
    ("evaluate", ["evaluate", "@model", "--data", "@nan"], r"NaN or inf"),
    ("evaluate", ["evaluate", "@model", "--data", "@d4"], r"d=4 columns, but the model or problem has d=3"),
    ("evaluate", ["evaluate", "@model", "--data", "@zero_rows"], r"0 points"),
    ("evaluate", ["evaluate", "@model", "--data", "@complex"], r"is complex"),
    ("evaluate", ["evaluate", "@model", "--data", "@list_meta"], r"'meta' that is not a JSON object"),
    ("evaluate", ["evaluate", "@model", "--data", "@meta_d6"], r"metadata says d=6 but q has 3 columns"),
    ("evaluate", ["evaluate", "@model", "--data", "@model"], r"has no array 'q'"),
    ("evaluate", ["evaluate", "@vae", "--data", "@d4"], r"d=4 columns, but the model or problem has d=3"),
    ("evaluate", ["evaluate", "@model", "--data", "@dataset", "--probes", "0"], r"n_probes must be an integer >= 1"),
    ("evaluate", ["evaluate", "@model", "--data", "@dataset", "--probes", "-10"], r"n_probes must be an integer >= 1"),
    ("evaluate", ["evaluate", "@model", "--data", "@dataset", "--seed", "x"], r"invalid int value: 'x'"),
    ("evaluate", ["evaluate", "@model"], r"required: --data"),
    # plan
    ("plan", ["plan", "no-such-problem"], r"Unknown problem 'no-such-problem'\. Available"),
    ("plan", ["plan", "hourglass", "--planner", "prm*"], r"Unknown planner 'prm\*'\. Available"),
    ("plan", ["plan", "hourglass", "--time", "-1"], r"time_limit must be > 0, got -1"),
    ("plan", ["plan", "hourglass", "--time", "0"], r"time_limit must be > 0, got 0"),
    ("plan", ["plan", "hourglass", "--time", "nan"], r"time_limit must be > 0, got nan"),
    ("plan", ["plan", "hourglass", "--time", "soon"], r"invalid float value: 'soon'"),
    ("plan", ["plan", "hourglass", "--seed", "-1"], r"seed must be an integer in \[0, 2\*\*64\), got -1"),
    ("plan", ["plan", "hourglass", "--seed", "2.5"], r"invalid int value"),
    ("plan", ["plan", "hourglass", "--constraint", "@missing"], r"Model file .* does not exist"),
    ("plan", ["plan", "hourglass", "--constraint", "@foreign"], r"not a learned-constraints model"),
    ("plan", ["plan", "hourglass", "--constraint", "@truncated"], r"corrupt|not a learned-constraints model"),
    ("plan", ["plan", "hourglass", "--constraint", "@pickle_npz"], r"Cannot read model file"),
    ("plan", ["plan", "cup-carry", "--constraint", "@model"], r"trained with d=3, but problem 'cup-carry' has d=6"),
    ("plan", ["plan", "hourglass", "--plot", "@new:no_folder/plan.png"], r"Output folder .* does not exist"),
    ("plan", ["plan", "hourglass", "--plot", "@root"], r"is a folder"),
    # benchmark
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--runs", "0", "--out", "@new:b"],
        r"runs must be an integer >= 1, got 0",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--runs", "-2", "--out", "@new:b"],
        r"runs must be an integer >= 1",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--time", "-5", "--out", "@new:b"],
        r"time limit must be > 0 seconds, got -5",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--time", "0", "--out", "@new:b"],
        r"time limit must be > 0",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--workers", "0", "--out", "@new:b"],
        r"workers must be an integer >= 1",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--seed", "0", "--out", "@new:b"],
        r"seed must be an integer >= 1",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--seed", "x", "--out", "@new:b"],
        r"invalid int value",
    ),
    (
        "benchmark",
        [
            "benchmark",
            "--problem",
            "hourglass",
            "--constraint",
            "analytic",
            "--constraint",
            "analytic",
            "--out",
            "@new:b",
        ],
        r"given twice",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "no-such-problem", "--constraint", "analytic", "--runs", "1", "--out", "@new:b"],
        r"Unknown problem 'no-such-problem'",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "@missing", "--runs", "1", "--out", "@new:b"],
        r"does not exist|Unknown constraint",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "@foreign", "--runs", "1", "--out", "@new:b"],
        r"not a learned-constraints model",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "cup-carry", "--constraint", "@model", "--runs", "1", "--out", "@new:b"],
        r"d=3, l=1, but problem 'cup-carry' needs d=6",
    ),
    (
        "benchmark",
        ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--runs", "1", "--out", "@dataset"],
        r"file|folder",
    ),
    ("benchmark", ["benchmark", "--constraint", "analytic"], r"required: --problem"),
    # export
    ("export", ["export", "@missing", "--out", "@new:e"], r"Model file .* does not exist"),
    ("export", ["export", "@empty", "--out", "@new:e"], r"Cannot read model file"),
    ("export", ["export", "@foreign", "--out", "@new:e"], r"not a learned-constraints model"),
    ("export", ["export", "@dataset", "--out", "@new:e"], r"not a learned-constraints model"),
    ("export", ["export", "@pickle_npz", "--out", "@new:e"], r"Cannot read model file"),
    ("export", ["export", "@vae", "--out", "@new:e"], r"VAE|cannot be exported|one tanh MLP"),
    ("export", ["export", "@model", "--out", "@dataset"], r"is a file; give a folder"),
    ("export", ["export", "@model", "--out", "@root"], r"empty|not empty"),
    ("export", ["export", "@model", "--out", "@new:e", "--class-name", "1bad name"], r"[Cc]lass name"),
    ("export", ["export", "@model", "--out", "@new:e", "--class-name", "class"], r"is a C\+\+ keyword"),
    ("export", ["export", "@model", "--out", "@new:e", "--format", "onnx"], r"invalid choice: 'onnx'"),
]


@pytest.mark.parametrize("entry, argv, match", CLI_CASES, ids=[f"{case[0]}-{i}" for i, case in enumerate(CLI_CASES)])
def test_cli_bad_input_exits_2_with_one_line(entry, argv, match, files, model_file, vae_file, capsys):
    argv = [_file(files, model_file, vae_file, token) for token in argv]
    _expect_cli_error(argv, capsys, match)
    assert not (files["root"] / SIDE_EFFECT).exists(), "a pickle in a data or model file was executed"
    # A failed command creates no output: no results folder (it would block the corrected rerun), no file.
    for name in ("a.npz", "m.npz", "b", "e"):
        assert not (files["root"] / name).exists(), f"the failed command created {name}"
    CASES[f"CLI {entry}"] += 1


OVERWRITE_CASES = [
    ("dataset", ["dataset", "sphere", "--out", "{out}", "--n", "0"]),
    ("dataset", ["dataset", "nav", "--out", "{out}", "--n", "-1"]),
    ("train", ["train", "ecomann", "--data", "@nan", "--out", "{out}", "--quiet"]),
    ("train", ["train", "ecomann", "--data", "@demos_ragged", "--out", "{out}", "--quiet"]),
    (
        "train",
        [
            "train",
            "ecomann",
            "--data",
            "@identical",
            "--out",
            "{out}",
            "--epochs",
            "1",
            "--refinement-iterations",
            "0",
            "--quiet",
        ],
    ),
    ("train", ["train", "ecomann", "--data", "@dataset", "--out", "{out}", "--codim", "3", "--quiet"]),
    ("train", ["train", "vae", "--data", "@dataset", "--out", "{out}", "--latent-dim", "4", "--quiet"]),
    ("plan", ["plan", "hourglass", "--time", "-1", "--plot", "{out}"]),
    ("plan", ["plan", "cup-carry", "--constraint", "@model", "--plot", "{out}"]),
    ("export", ["export", "@foreign", "--out", "{folder}"]),
    ("export", ["export", "@vae", "--out", "{folder}"]),
]


@pytest.mark.parametrize(
    "entry, argv", OVERWRITE_CASES, ids=[f"{case[0]}-{i}" for i, case in enumerate(OVERWRITE_CASES)]
)
def test_failed_command_leaves_existing_output_byte_identical(
    entry, argv, files, model_file, vae_file, tmp_path, capsys
):
    out = tmp_path / "existing.out"
    original = b"earlier output \x00\x01 that must survive\n" * 50
    out.write_bytes(original)
    folder = tmp_path / "export_dir"
    folder.mkdir()
    argv = [
        str(out)
        if token == "{out}"
        else str(folder)
        if token == "{folder}"
        else _file(files, model_file, vae_file, token)
        for token in argv
    ]
    _expect_cli_error(argv, capsys, r"error")
    assert out.read_bytes() == original
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing.out", "export_dir"], "a temporary file was left"
    assert list(folder.iterdir()) == [], "a failed export wrote into the folder"
    CASES[f"CLI {entry}"] += 1


# -- API matrix --------------------------------------------------------------------------------------

GOOD = _sphere_points(60, 11)
BAD_ARRAYS = {
    "1-D": (np.linspace(0, 1, 30), InvalidData, r"must be 2-D"),
    "3-D": (np.zeros((20, 3, 2)), InvalidData, r"must be 2-D"),
    "NaN": (
        np.where(np.arange(60)[:, None] == 4, np.nan, GOOD),
        InvalidData,
        r"NaN or inf in 1 row\(s\) \(first: row 4\)",
    ),
    "inf": (np.where(np.arange(60)[:, None] == 9, -np.inf, GOOD), InvalidData, r"NaN or inf"),
    "strings": ([["a", "b", "c"]] * 20, InvalidData, r"numeric array"),
    "ragged": ([[1.0, 2.0, 3.0], [1.0, 2.0]], InvalidData, r"numeric array"),
    "empty": (np.zeros((0, 3)), InvalidData, r"0 points"),
    "complex": (GOOD + 1j, InvalidData, r"X is complex"),
}


@pytest.mark.parametrize("case", sorted(BAD_ARRAYS))
def test_ecomann_fit_rejects_bad_arrays(case):
    X, error, match = BAD_ARRAYS[case]
    with pytest.raises(error, match=match):
        lc.ECoMaNN(refinement_iterations=0, epochs=1, progress=False).fit(X)
    CASES["lc.ECoMaNN.fit"] += 1


@pytest.mark.parametrize("case", sorted(BAD_ARRAYS))
def test_vae_fit_rejects_bad_arrays(case):
    X, error, match = BAD_ARRAYS[case]
    with pytest.raises(error, match=match):
        lc.VAE(latent_dim=2, epochs=1, progress=False).fit(X)
    CASES["lc.VAE.fit"] += 1


ECOMANN_CASES = [
    ({}, np.tile([[1.0, 2.0, 3.0]], (40, 1)), InvalidData, r"All points of X are equal"),
    ({}, _sphere_points(8, 12), InvalidData, r"8 points.*needs at least 11"),
    ({}, np.linspace(0, 1, 40)[:, None], InvalidData, r"d=1; learning a constraint needs d >= 2"),
    ({"codim": 0}, GOOD, InvalidOption, r"codim|l"),
    ({"codim": 3}, GOOD, InvalidOption, r"1 <= l <= d-1 = 2"),
    ({"codim": -1}, GOOD, InvalidOption, r"codim|l"),
    ({"codim": 1.5}, GOOD, InvalidOption, r"codim|l"),
    ({"epochs": 0}, GOOD, InvalidOption, r"epochs"),
    ({"epochs": -2}, GOOD, InvalidOption, r"epochs"),
    ({"seed": "zero"}, GOOD, InvalidOption, r"seed must be an integer"),
    ({"seed": 1.5}, GOOD, InvalidOption, r"seed must be an integer"),
    ({"hidden_sizes": ()}, GOOD, InvalidData, r"No affine constraint fits the data: .*no clear split"),
    ({"hidden_sizes": (8, 0)}, GOOD, InvalidOption, r"hidden_sizes"),
    ({"epsilon": -0.1}, GOOD, InvalidOption, r"epsilon must be > 0 and finite, or None; got -0\.1"),
    ({"epsilon": float("inf")}, GOOD, InvalidOption, r"epsilon must be > 0 and finite, or None; got inf"),
    ({"hidden_sizes": 5}, GOOD, InvalidOption, r"hidden_sizes must be a sequence of integers >= 1 .*got 5"),
    ({"hidden_sizes": (8.5,)}, GOOD, InvalidOption, r"hidden_sizes must be a sequence of integers >= 1"),
    ({"n_neighbors": 10.5}, GOOD, InvalidOption, r"n_neighbors must be an integer >= 2, got 10\.5"),
    ({"batch_size": 2.5}, GOOD, InvalidOption, r"batch_size must be an integer >= 1, got 2\.5"),
    ({"learning_rate": float("nan")}, GOOD, InvalidOption, r"learning_rate must be > 0, got nan"),
    ({"patience": 0}, GOOD, InvalidOption, r"patience must be an integer >= 1 or None, got 0"),
    ({"codim": True}, GOOD, InvalidOption, r"codim must be an integer or None, got True"),
    ({"n_levels": 0}, GOOD, InvalidOption, r"n_levels must be an integer >= 1"),
    ({"n_neighbors": 0}, GOOD, InvalidOption, r"n_neighbors|K"),
    ({"n_neighbors": 100}, GOOD, InvalidData, r"needs at least 101"),
    ({"batch_size": 0}, GOOD, InvalidOption, r"batch_size"),
    ({"learning_rate": -1.0}, GOOD, InvalidOption, r"learning_rate"),
    ({"validation_fraction": 1.5}, GOOD, InvalidOption, r"validation_fraction"),
    ({"mining_rounds": -1}, GOOD, InvalidOption, r"mining_rounds"),
    ({"max_points_per_epoch": 0}, GOOD, InvalidOption, r"max_points_per_epoch"),
]


@pytest.mark.parametrize("kwargs, X, error, match", ECOMANN_CASES, ids=[str(c[0]) or "data" for c in ECOMANN_CASES])
def test_ecomann_fit_rejects_bad_options_and_degenerate_data(kwargs, X, error, match):
    with pytest.raises(error, match=match):
        lc.ECoMaNN(**{"epochs": 1, "progress": False, **kwargs}).fit(X)
    CASES["lc.ECoMaNN.fit"] += 1


def test_ecomann_on_every_point_duplicated_learns_or_says_so():
    """Each point twice: local PCA sees a zero-distance neighbour; the fit must still give a finite model."""
    X = np.repeat(_sphere_points(60, 13), 2, axis=0)
    fitted = lc.ECoMaNN(refinement_iterations=0, epochs=1, progress=False, seed=0).fit(X)
    assert fitted.codim == 1 and np.isfinite(fitted.h(X)).all()
    assert np.isfinite(fitted.jacobian(X[:5])).all()
    CASES["lc.ECoMaNN.fit"] += 1


VAE_CASES = [
    ({"latent_dim": 0}, GOOD, InvalidOption, r"latent_dim must be an integer >= 1"),
    ({"latent_dim": -1}, GOOD, InvalidOption, r"latent_dim must be an integer >= 1"),
    ({"latent_dim": 1.5}, GOOD, InvalidOption, r"latent_dim must be an integer >= 1"),
    ({"latent_dim": 3}, GOOD, InvalidOption, r"latent_dim"),
    ({"latent_dim": 4}, GOOD, InvalidOption, r"latent_dim=4 exceeds the data's dimension d=3"),
    ({"latent_dim": 2, "epochs": 0}, GOOD, InvalidOption, r"epochs"),
    ({"latent_dim": 2, "seed": "a"}, GOOD, InvalidOption, r"seed must be an integer, got 'a'"),
    ({"latent_dim": 2, "seed": 1.5}, GOOD, InvalidOption, r"seed must be an integer, got 1\.5"),
    ({"latent_dim": 2, "beta": -1.0}, GOOD, InvalidOption, r"beta must be a finite number >= 0"),
    ({"latent_dim": 2, "batch_size": 0}, GOOD, InvalidOption, r"batch_size"),
    ({"latent_dim": True}, GOOD, InvalidOption, r"latent_dim must be an integer >= 1"),
    ({"latent_dim": 2, "epochs": 2.5}, GOOD, InvalidOption, r"epochs must be an integer >= 1, got 2\.5"),
    ({"latent_dim": 2, "learning_rate": float("nan")}, GOOD, InvalidOption, r"learning_rate must be > 0"),
    ({"latent_dim": 2, "validation_fraction": 1.0}, GOOD, InvalidOption, r"validation_fraction must be in \[0, 1\)"),
    ({"latent_dim": 2, "hidden_sizes": (8.5,)}, GOOD, InvalidOption, r"hidden_sizes must be positive integers"),
    ({"latent_dim": 2, "foot_steps": -1}, GOOD, InvalidOption, r"foot_steps must be an integer >= 0"),
    ({"latent_dim": 2, "beta": float("inf")}, GOOD, InvalidOption, r"beta must be a finite number >= 0, got inf"),
    ({"latent_dim": 2}, _sphere_points(2, 14), InvalidData, r"points"),
    ({"latent_dim": 2}, np.tile([[1.0, 2.0, 3.0]], (40, 1)), InvalidData, r"All points of X are equal"),
]


@pytest.mark.parametrize("kwargs, X, error, match", VAE_CASES, ids=[str(i) for i in range(len(VAE_CASES))])
def test_vae_fit_rejects_bad_options_and_degenerate_data(kwargs, X, error, match):
    with pytest.raises(error, match=match):
        lc.VAE(**{"epochs": 1, "progress": False, **kwargs}).fit(X)
    CASES["lc.VAE.fit"] += 1


MODEL_CALL_CASES = [
    (
        "h",
        np.zeros(3),
        {},
        InvalidData,
        r"shape \(3,\); expected \(N, 3\)\. For a single point use X\.reshape\(1, -1\)",
    ),
    ("h", np.zeros((5, 4)), {}, DimensionMismatch, r"d=4 columns, but the model or problem has d=3"),
    ("h", np.zeros((5, 2)), {}, DimensionMismatch, r"d=2 columns"),
    ("h", np.zeros((2, 3, 3)), {}, InvalidData, r"must be 2-D"),
    ("h", np.array([[np.nan, 0.0, 0.0]]), {}, InvalidData, r"NaN or inf"),
    ("h", [["x", "y", "z"]], {}, InvalidData, r"numeric array"),
    ("h", np.zeros((2, 3)) + 1j, {}, InvalidData, r"is complex"),
    ("jacobian", np.zeros(3), {}, InvalidData, r"reshape\(1, -1\)"),
    ("jacobian", np.zeros((5, 4)), {}, DimensionMismatch, r"d=4"),
    ("jacobian", np.array([[0.0, np.inf, 0.0]]), {}, InvalidData, r"NaN or inf"),
    ("value_and_jacobian", np.zeros((1, 7)), {}, DimensionMismatch, r"d=7"),
    ("project", np.zeros(3), {}, InvalidData, r"reshape\(1, -1\)"),
    ("project", np.zeros((5, 4)), {}, DimensionMismatch, r"d=4"),
    ("project", np.array([[np.nan, 0.0, 0.0]]), {}, InvalidData, r"NaN or inf"),
    ("project", np.ones((2, 3)), {"tol": -1.0}, InvalidOption, r"tol must be a finite number > 0, got -1\.0"),
    ("project", np.ones((2, 3)), {"tol": 0.0}, InvalidOption, r"tol"),
    ("project", np.ones((2, 3)), {"tol": float("nan")}, InvalidOption, r"tol must be a finite number > 0"),
    ("project", np.ones((2, 3)), {"max_iter": 2.5}, InvalidOption, r"max_iter must be an integer >= 0, got 2\.5"),
    ("project", np.ones((2, 3)), {"max_iter": -5}, InvalidOption, r"max_iter must be an integer >= 0, got -5"),
]


@pytest.mark.parametrize(
    "method, X, kwargs, error, match", MODEL_CALL_CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(MODEL_CALL_CASES)]
)
def test_model_methods_reject_bad_points(model, method, X, kwargs, error, match):
    with pytest.raises(error, match=match):
        getattr(model, method)(X, **kwargs)
    CASES["model h/jacobian/project"] += 1


@pytest.mark.parametrize("method", ["h", "jacobian", "project", "save"])
@pytest.mark.parametrize("kind", ["ECoMaNN", "VAE"])
def test_unfitted_model_says_fit_first(kind, method, tmp_path):
    estimator = lc.ECoMaNN() if kind == "ECoMaNN" else lc.VAE(latent_dim=2)
    argument = tmp_path / "m.npz" if method == "save" else np.zeros((1, 3))
    with pytest.raises(NotFitted, match=r"not fitted yet; call fit\(X\) first"):
        getattr(estimator, method)(argument)
    assert not (tmp_path / "m.npz").exists()
    CASES["model h/jacobian/project"] += 1


def _write_checkpoint_variant(path, source, case):
    """A copy of a real checkpoint, corrupted as ``case`` says."""
    import json

    with np.load(source, allow_pickle=False) as archive:
        meta = json.loads(str(archive["meta"]))
        arrays = {name: archive[name] for name in archive.files if name != "meta"}
    text = None
    if case == "unknown_kind":
        meta["kind"] = "svm"
    elif case == "newer_format":
        meta["format_version"] = 99
    elif case == "no_arrays":
        arrays = {}
    elif case == "meta_says_d5":
        meta["fitted"]["ambient_dim_"] = 5
    elif case == "codim_not_int":
        meta["fitted"]["codim_"] = "x"
    elif case == "array_shape":
        arrays["array/input_offset_"] = np.zeros((2, 2, 2))
    elif case == "nan_weights":
        arrays["array/network_"] = np.full_like(arrays["array/network_"], np.nan)
    elif case == "meta_is_a_list":
        text = "[1, 2]"
    elif case == "meta_not_json":
        text = "{not json"
    np.savez(path, meta=np.array(json.dumps(meta) if text is None else text), **arrays)
    return path


CORRUPT_CHECKPOINTS = {
    "unknown_kind": r"kind 'svm', which this version cannot load \(known: .*ecomann",
    "newer_format": r"newer than this library's 2\. Upgrade",
    "no_arrays": r"incomplete or corrupt: the checkpoint has no 'network_'",
    "meta_says_d5": r"incomplete or corrupt: domain_ has shape \(2, 3\), expected \(2, 5\)",
    "codim_not_int": r"incomplete or corrupt: codim_ holds 'x', expected a JSON int",
    "array_shape": r"incomplete or corrupt: input_offset_ has shape \(2, 2, 2\), expected \(3,\)",
    "nan_weights": r"holds NaN or inf in 'network_': the training diverged or the file is corrupt",
    "meta_is_a_list": r"not a learned-constraints model \(format None",
    "meta_not_json": r"Cannot read model file .*corrupt, truncated",
}


@pytest.mark.parametrize("case", sorted(CORRUPT_CHECKPOINTS))
def test_corrupt_checkpoint_is_refused_in_one_line_by_load_and_the_cli(case, model_file, tmp_path, capsys):
    path = _write_checkpoint_variant(tmp_path / f"{case}.npz", model_file, case)
    with pytest.raises(CheckpointError, match=CORRUPT_CHECKPOINTS[case]):
        lc.load(path)
    CASES["lc.load"] += 1
    _expect_cli_error(
        ["evaluate", str(path), "--data", str(tmp_path / "unused.npy")], capsys, CORRUPT_CHECKPOINTS[case]
    )
    CASES["CLI evaluate"] += 1


LOAD_CASES = [
    ("missing", CheckpointError, r"does not exist\. Train one"),
    ("empty", CheckpointError, r"Cannot read model file .*corrupt, truncated"),
    ("truncated", CheckpointError, r"corrupt|not a learned-constraints model"),
    ("foreign", CheckpointError, r"not a learned-constraints model \(no metadata\)"),
    ("dataset", CheckpointError, r"not a learned-constraints model \(format None"),
    ("text_npy", CheckpointError, r"Cannot read model file"),
    ("pickle_npy", CheckpointError, r"Cannot read model file|not a learned-constraints model"),
    ("pickle_npz", CheckpointError, r"Cannot read model file"),
    ("folder", CheckpointError, r"does not exist"),
]


@pytest.mark.parametrize("case, error, match", LOAD_CASES, ids=[c[0] for c in LOAD_CASES])
def test_load_refuses_bad_files_and_runs_nothing(case, error, match, files, model_file, tmp_path):
    if case == "folder":
        path = files["root"]
    else:
        path = files[case]
    with pytest.raises(error, match=match):
        lc.load(path)
    assert not (files["root"] / SIDE_EFFECT).exists(), "lc.load executed code from a pickle"
    CASES["lc.load"] += 1


READ_CASES = [
    ("missing", CheckpointError, r"does not exist\. Generate one"),
    ("empty", CheckpointError, r"corrupt or truncated"),
    ("truncated", CheckpointError, r"corrupt or truncated"),
    ("foreign", CheckpointError, r"has no array 'q'"),
    ("text_npy", CheckpointError, r"Cannot read data file"),
    ("pickle_npy", CheckpointError, r"Cannot read data file"),
    ("pickle_npz", CheckpointError, r"Cannot read data file"),
    ("unknown_ext", CheckpointError, r"unknown extension '\.txt'"),
    ("ragged_csv", CheckpointError, r"Cannot read data file"),
    ("words_csv", CheckpointError, r"Cannot read data file"),
    ("empty_csv", LearnedConstraintsError, r"0 points|Cannot read|2-D"),
    ("one_d", InvalidData, r"must be 2-D"),
    ("three_d", InvalidData, r"must be 2-D"),
    ("nan", InvalidData, r"NaN or inf in 1 row\(s\) \(first: row 7\)"),
    ("inf_csv", InvalidData, r"NaN or inf in 1 row\(s\) \(first: row 3\)"),
    ("zero_rows", InvalidData, r"0 points; at least 1"),
    ("root", CheckpointError, r"does not exist"),
    ("complex", InvalidData, r"is complex; configurations must be real numbers"),
    ("list_meta", CheckpointError, r"'meta' that is not a JSON object"),
    ("meta_d6", CheckpointError, r"inconsistent: its metadata says d=6 but q has 3 columns"),
]


@pytest.mark.parametrize("case, error, match", READ_CASES, ids=[c[0] for c in READ_CASES])
def test_read_points_rejects_bad_files(case, error, match, files):
    with pytest.raises(error, match=match):
        read_points(files[case])
    assert not (files["root"] / SIDE_EFFECT).exists(), "read_points executed code from a pickle"
    CASES["data_files.read_points"] += 1


def test_read_points_keeps_duplicates_and_identical_points_for_the_estimator_to_judge(files):
    X, _ = read_points(files["identical"])
    assert X.shape == (60, 3) and (X == X[0]).all()
    X, _ = read_points(files["duplicated"])
    assert X.shape == (80, 3)
    CASES["data_files.read_points"] += 1


META = {"name": "t", "ambient_dim": 3, "codim": 1, "kind": "equality", "seed": 0}
WRITE_CASES = [
    ("no_folder", GOOD, META, InvalidOption, r"Output folder .* does not exist"),
    ("meta", GOOD, {"name": "t"}, InvalidData, r"metadata lacks \['ambient_dim', 'codim', 'kind', 'seed'\]"),
    ("meta_d", GOOD, {**META, "ambient_dim": 4}, InvalidData, r"Metadata says d=4 but q has 3 columns"),
    ("nan", BAD_ARRAYS["NaN"][0], META, InvalidData, r"NaN or inf"),
    ("one_d", np.zeros(3), META, InvalidData, r"must be 2-D"),
]


@pytest.mark.parametrize("case, q, meta, error, match", WRITE_CASES, ids=[c[0] for c in WRITE_CASES])
def test_write_dataset_rejects_bad_input_and_keeps_the_old_file(case, q, meta, error, match, tmp_path):
    out = tmp_path / ("missing/d.npz" if case == "no_folder" else "d.npz")
    if case != "no_folder":
        out.write_bytes(b"old dataset")
    with pytest.raises(error, match=match):
        write_dataset(out, q, meta)
    if case != "no_folder":
        assert out.read_bytes() == b"old dataset" and len(list(tmp_path.iterdir())) == 1
    CASES["data_files.write_dataset"] += 1


def _generate(**kwargs):
    from problems.datasets import generate_dataset

    return generate_dataset(**{"progress": False, **kwargs})


GENERATE_CASES = [
    ({"name": "no-such"}, UnknownName, r"Unknown dataset 'no-such'\. Available: circle, handover"),
    ({"name": "sphere", "n": 0}, InvalidOption, r"N must be an integer >= 1, got 0"),
    ({"name": "sphere", "n": -3}, InvalidOption, r"N must be an integer >= 1"),
    ({"name": "sphere", "n": 2.5}, InvalidOption, r"N must be an integer >= 1, got 2\.5"),
    ({"name": "sphere", "n": True}, InvalidOption, r"N must be an integer >= 1, got True"),
    ({"name": "sphere", "n": "10"}, InvalidOption, r"N must be an integer"),
    ({"name": "sphere", "n": 10, "seed": -1}, InvalidOption, r"seed must be a non-negative integer"),
    ({"name": "sphere", "n": 10, "seed": 0.5}, InvalidOption, r"seed must be a non-negative integer"),
    ({"name": "sphere", "n": 10, "seed": "s"}, InvalidOption, r"seed must be a non-negative integer"),
    ({"name": "sphere", "n": 10, "max_attempts": 0}, InvalidOption, r"max_attempts must be >= 1"),
    ({"name": "nav", "n": 50, "max_attempts": 3}, InvalidOption, r"Ask for fewer points, or raise max_attempts"),
]


@pytest.mark.parametrize("kwargs, error, match", GENERATE_CASES, ids=[str(i) for i in range(len(GENERATE_CASES))])
def test_generate_dataset_rejects_bad_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        _generate(**kwargs)
    CASES["problems.datasets.generate_dataset"] += 1


class _NoDimensions:
    pass


CONSTRAINT_CASES = [
    ({"evaluation": "fastest"}, UnknownName, r"Unknown evaluation 'fastest'"),
    ({"tolerance": -1.0}, InvalidOption, r"tolerance must be a finite number > 0"),
    ({"tolerance": 0.0}, InvalidOption, r"tolerance must be a finite number > 0"),
    ({"tolerance": float("nan")}, InvalidOption, r"tolerance must be a finite number > 0"),
    ({"max_iterations": 0}, InvalidOption, r"max_iterations must be an integer >= 1"),
    ({"max_iterations": 2.5}, InvalidOption, r"max_iterations must be an integer >= 1"),
]


@pytest.mark.parametrize("kwargs, error, match", CONSTRAINT_CASES, ids=[str(i) for i in range(len(CONSTRAINT_CASES))])
def test_learned_constraint_rejects_bad_options(model, kwargs, error, match):
    with pytest.raises(error, match=match):
        lc.LearnedConstraint(model, **kwargs)
    CASES["lc.LearnedConstraint"] += 1


def test_learned_constraint_rejects_unfitted_and_foreign_models():
    with pytest.raises(NotFitted, match=r"call fit\(X\) first"):
        lc.LearnedConstraint(lc.ECoMaNN())
    with pytest.raises(InvalidOption, match=r"ambient_dim|dimensions"):
        lc.LearnedConstraint(_NoDimensions())
    CASES["lc.LearnedConstraint"] += 2


@pytest.mark.parametrize(
    "x, error, match",
    [
        (np.zeros(4), DimensionMismatch, r"4|3"),
        (np.zeros(2), DimensionMismatch, r"2|3"),
        (np.array([np.nan, 0.0, 1.0]), InvalidData, r"NaN or inf"),
        (np.array([0.0, np.inf, 1.0]), InvalidData, r"NaN or inf"),
    ],
    ids=["d4", "d2", "nan", "inf"],
)
def test_learned_constraint_callbacks_reject_bad_states(model, x, error, match):
    constraint = lc.LearnedConstraint(model, evaluation="autograd")
    out = np.zeros(1)
    with pytest.raises(error, match=match):
        constraint.function(x, out)
    CASES["lc.LearnedConstraint"] += 1


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"time_limit": -1.0}, InvalidOption, r"time_limit must be > 0, got -1"),
        ({"time_limit": 0.0}, InvalidOption, r"time_limit must be > 0"),
        ({"planner": "prm"}, UnknownName, r"Unknown planner 'prm'"),
        ({"n_candidates": 0}, InvalidOption, r"n_candidates must be >= 1"),
        ({"max_iterations": 0}, InvalidOption, r"max_iterations and patience must be >= 1"),
        ({"goal_bias": 1.5}, InvalidOption, r"goal_bias must be in \[0, 1\]"),
        ({"delta": 0.0}, InvalidOption, r"delta must be > 0"),
        ({"seed": -1}, InvalidOption, r"seed must be an integer in \[0, 2\*\*64\), got -1"),
        ({"seed": 2**64}, InvalidOption, r"seed must be an integer in \[0, 2\*\*64\)"),
        ({"seed": 1.5}, InvalidOption, r"seed must be an integer in \[0, 2\*\*64\), got 1\.5"),
        ({"max_iterations": 2.5}, InvalidOption, r"max_iterations must be an integer, got 2\.5"),
        ({"n_candidates": "3"}, InvalidOption, r"n_candidates must be an integer, got '3'"),
        ({"time_limit": "5"}, InvalidOption, r"time_limit must be a number, got '5'"),
        ({"planner_range": float("nan")}, InvalidOption, r"planner_range must be > 0 or None, got nan"),
    ],
    ids=[
        "time-neg",
        "time-0",
        "planner",
        "candidates",
        "iterations",
        "goal_bias",
        "delta",
        "seed-neg",
        "seed-big",
        "seed-float",
        "iterations-float",
        "candidates-str",
        "time-str",
        "range-nan",
    ],
)
def test_smp_options_reject_absurd_settings(kwargs, error, match):
    from planners import SMPOptions

    with pytest.raises(error, match=match):
        SMPOptions(**kwargs)
    CASES["planners.plan"] += 1


def test_plan_rejects_wrong_constraints_for_the_problem(model):
    from planners import SMPOptions, plan
    from problems.analytic import Sphere
    from problems.registry import get_problem

    problem = get_problem("hourglass")
    options = SMPOptions(time_limit=1.0)
    with pytest.raises(InvalidOption, match=rf"one constraint per stage \({problem.n_stages}\), got 1"):
        plan(problem, options, [problem.manifolds[0]])
    with pytest.raises(InvalidOption, match=r"is 'sphere', not an ompl\.base\.Constraint \(or None: free\)"):
        plan(problem, options, ["sphere"] * problem.n_stages)
    with pytest.raises(InvalidOption, match=r"followed by the free stage 'sphere'.*goal configuration of its own"):
        plan(problem, options, [problem.manifolds[0], None, problem.manifolds[2]])
    cup = get_problem("cup-carry")
    with pytest.raises(DimensionMismatch, match=r"d|dimension"):
        plan(cup, options, [lc.LearnedConstraint(model)] * cup.n_stages)
    from planners.learned_stages import constraints_with_model

    with pytest.raises(DimensionMismatch, match=r"trained with d=3, but problem 'cup-carry' has d=6"):
        constraints_with_model(cup, model)
    with pytest.raises(CheckpointError, match=r"does not exist"):
        constraints_with_model(problem, "/nonexistent/model.npz")
    assert Sphere is not None
    CASES["planners.plan"] += 5


@pytest.mark.parametrize(
    "bounds, kwargs, error, match",
    [
        ((np.zeros(2), np.ones(3)), {}, InvalidData, r"bounds must be two vectors of shape \(d,\)"),
        ((np.ones(3), np.zeros(3)), {}, InvalidData, r"lower bound below its upper bound"),
        ((np.full(3, np.nan), np.ones(3)), {}, InvalidData, r"finite"),
        ((-np.ones(4), np.ones(4)), {}, DimensionMismatch, r"4|3"),
        ((-np.ones(3), np.ones(3)), {"kind": "curved"}, UnknownName, r"Unknown constrained state space kind"),
        (
            (-np.ones(3), np.ones(3)),
            {"kind": "atlas", "anchors": [np.zeros(4)]},
            DimensionMismatch,
            r"anchors\[0\] has shape \(4,\); expected \(3,\)",
        ),
        (
            (-np.ones(3), np.ones(3)),
            {"kind": "atlas", "anchors": [np.full(3, np.nan)]},
            InvalidData,
            r"anchors\[0\] contains NaN or inf",
        ),
    ],
    ids=["shape", "order", "nan", "d", "kind", "anchor-d", "anchor-nan"],
)
def test_constrained_state_space_rejects_bad_bounds(model, bounds, kwargs, error, match):
    constraint = lc.LearnedConstraint(model, evaluation="autograd")
    with pytest.raises(error, match=match):
        lc.constrained_state_space(*bounds, constraint, **kwargs)
    CASES["lc.constrained_state_space"] += 1


SUBPROCESS_CASES = [
    ("plan", ["plan", "cup-carry", "--constraint", "@model"], r"trained with d=3, but problem 'cup-carry' has d=6"),
    ("train", ["train", "ecomann", "--data", "@empty_csv", "--out", "@new:m.npz"], r"0 points"),
    ("evaluate", ["evaluate", "@truncated", "--data", "@dataset"], r"corrupt|not a learned-constraints model"),
]


@pytest.mark.parametrize("entry, argv, match", SUBPROCESS_CASES, ids=[c[0] for c in SUBPROCESS_CASES])
def test_real_process_stderr_is_one_line(entry, argv, match, files, model_file, vae_file):
    """As a user sees it: warnings and exit-time messages (e.g. nanobind's) would show up here."""
    import subprocess
    import sys

    argv = [_file(files, model_file, vae_file, token) for token in argv]
    done = subprocess.run(
        [sys.executable, "-m", "learned_constraints", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=files["root"],
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert re.search(match, done.stderr) and "Traceback" not in done.stderr
    CASES[f"CLI {entry}"] += 1


def test_zz_case_counts(capsys):
    """Print the number of bad-input cases tested and handled per entry point (run last)."""
    with capsys.disabled():
        print("\nbad-input cases tested and handled, per entry point:")
        for entry, count in sorted(CASES.items()):
            print(f"  {entry:40s} {count:4d}")
        print(f"  {'total':40s} {sum(CASES.values()):4d}")
    assert sum(CASES.values()) > 0
