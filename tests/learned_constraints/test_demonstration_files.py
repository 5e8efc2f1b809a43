"""``read_demonstrations``: every format of recorded demonstrations, and every bad one in one line."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from learned_constraints.data_files import read_points, write_dataset
from learned_constraints.demonstration_files import Demonstrations, read_demonstrations
from learned_constraints.exceptions import CheckpointError, InvalidData, UnknownName

SIDE_EFFECT = "pickle_ran.txt"


class _Exploit:
    """Unpickling this writes a file: proof that a reader executed code from the file."""

    def __init__(self, target: str) -> None:
        self.target = target

    def __reduce__(self):
        return (open, (self.target, "w"))


def _stroke(n: int, seed: int, d: int = 3) -> np.ndarray:
    """A demonstration: n points along a random arc of the unit sphere, shape (n, d)."""
    rng = np.random.default_rng(seed)
    start, end = rng.normal(size=d), rng.normal(size=d)
    x = start + np.linspace(0.0, 1.0, n)[:, None] * (end - start)
    return x / np.linalg.norm(x, axis=1, keepdims=True)


# -- Good files ----------------------------------------------------------------------------------------


def test_an_npz_holds_one_demonstration_per_array_in_the_archives_order(tmp_path):
    strokes = {"zeta": _stroke(5, 0), "alpha": _stroke(4, 1), "mid": _stroke(6, 2)}
    np.savez(tmp_path / "strokes.npz", **strokes, meta=np.array(json.dumps({"robot": "panda"})))
    demonstrations = read_demonstrations(tmp_path / "strokes.npz")
    assert demonstrations.names == ("zeta", "alpha", "mid")
    assert demonstrations.n_demonstrations == 3 and demonstrations.n_points == 15
    assert demonstrations.ambient_dim == 3 and demonstrations.meta == {}
    np.testing.assert_array_equal(demonstrations.points, np.concatenate(list(strokes.values())))
    assert demonstrations.labels.tolist() == ["zeta"] * 5 + ["alpha"] * 4 + ["mid"] * 6
    np.testing.assert_array_equal(demonstrations.demonstration("alpha"), strokes["alpha"])


def test_positional_npz_arrays_keep_their_order_past_ten(tmp_path):
    strokes = [_stroke(3, seed) for seed in range(12)]
    np.savez(tmp_path / "strokes.npz", *strokes)
    demonstrations = read_demonstrations(tmp_path / "strokes.npz")
    assert demonstrations.names == tuple(f"arr_{i}" for i in range(12))


def test_a_folder_holds_one_demonstration_per_npy_or_csv_in_natural_order(tmp_path):
    folder = tmp_path / "demos"
    folder.mkdir()
    np.save(folder / "demo10.npy", _stroke(4, 10))
    np.save(folder / "demo2.npy", _stroke(3, 2))
    np.savetxt(folder / "demo1.csv", _stroke(5, 1), delimiter=",", header="q0,q1,q2", comments="")
    (folder / "notes.txt").write_text("recorded on Tuesday\n")
    (folder / ".hidden.npy").write_bytes(b"not an array")
    demonstrations = read_demonstrations(folder)
    assert demonstrations.names == ("demo1.csv", "demo2.npy", "demo10.npy")
    assert demonstrations.points.shape == (12, 3)
    np.testing.assert_allclose(demonstrations.demonstration("demo1.csv"), _stroke(5, 1))
    np.testing.assert_array_equal(demonstrations.demonstration("demo10.npy"), _stroke(4, 10))


@pytest.mark.parametrize(
    "text, names",
    [
        ("demonstration,q0,q1\n7,0.1,0.2\n7,0.3,0.4\n3,0.5,0.6\n3,0.7,0.8\n", ("7", "3")),
        ("Stroke,q0,q1\nb,0.1,0.2\nb,0.3,0.4\na,0.5,0.6\na,0.7,0.8\n", ("b", "a")),
        ("id,q0,q1\n1,0.1,0.2\n2,0.3,0.4\n1,0.5,0.6\n2,0.7,0.8\n", ("1", "2")),
        ("left,0.1,0.2\nleft,0.3,0.4\n# a comment\n\nright,0.5,0.6\nright,0.7,0.8\n", ("left", "right")),
        ("name,x,y\nleft,0.1,0.2\nleft,0.3,0.4\nright,0.5,0.6\nright,0.7,0.8\n", ("left", "right")),
    ],
    ids=["integer-ids", "header-any-case", "interleaved", "no-header", "other-header"],
)
def test_a_csv_whose_first_column_names_the_demonstration(tmp_path, text, names):
    (tmp_path / "strokes.csv").write_text(text)
    demonstrations = read_demonstrations(tmp_path / "strokes.csv")
    assert demonstrations.names == names and demonstrations.points.shape == (4, 2)
    np.testing.assert_allclose(demonstrations.points[:, 0], [0.1, 0.3, 0.5, 0.7])  # rows in the file's order
    assert demonstrations.labels.dtype.kind == "U" and sorted(set(demonstrations.labels)) == sorted(names)


@pytest.mark.parametrize(
    "text",
    ["0,0.1,0.2\n0,0.3,0.4\n1,0.5,0.6\n", "x,y,z\n0,0.1,0.2\n0,0.3,0.4\n1,0.5,0.6\n"],
    ids=["numbers-only", "numbers-under-a-header"],
)
def test_a_csv_of_numbers_is_one_demonstration_even_with_an_integer_first_column(tmp_path, text):
    (tmp_path / "points.csv").write_text(text)
    demonstrations = read_demonstrations(tmp_path / "points.csv")
    assert demonstrations.names == ("points.csv",) and demonstrations.points.shape == (3, 3)
    assert (demonstrations.labels == "points.csv").all()


def test_a_dataset_or_an_npy_is_one_demonstration_named_after_its_file(tmp_path):
    q = _stroke(20, 3)
    meta = {"name": "arc", "ambient_dim": 3, "codim": 1, "kind": "equality", "seed": 0}
    write_dataset(tmp_path / "arc.npz", q, meta)
    np.save(tmp_path / "arc.npy", q)
    for name in ("arc.npz", "arc.npy"):
        demonstrations = read_demonstrations(tmp_path / name)
        assert demonstrations.names == (name,) and demonstrations.n_demonstrations == 1
        np.testing.assert_array_equal(demonstrations.points, q)
        assert (demonstrations.labels == name).all()
    assert read_demonstrations(tmp_path / "arc.npz").meta == read_points(tmp_path / "arc.npz")[1]


def test_unknown_demonstration_lists_the_names(tmp_path):
    np.savez(tmp_path / "strokes.npz", a=_stroke(3, 0), b=_stroke(3, 1))
    with pytest.raises(UnknownName, match=r"Unknown demonstration 'c'\. Available: a, b\."):
        read_demonstrations(tmp_path / "strokes.npz").demonstration("c")


def test_demonstrations_check_their_labels():
    with pytest.raises(InvalidData, match=r"labels must have shape \(3,\)"):
        Demonstrations(np.zeros((3, 2)), np.array(["a", "a"]), ("a",))
    with pytest.raises(InvalidData, match=r"names must list each label once"):
        Demonstrations(np.zeros((3, 2)), np.array(["a", "a", "b"]), ("a",))


# -- Bad files -----------------------------------------------------------------------------------------


def _folder(tmp_path, arrays):
    folder = tmp_path / "demos"
    folder.mkdir()
    for name, array in arrays.items():
        np.save(folder / name, array)
    return folder


def _ragged_folder(tmp_path):
    return _folder(tmp_path, {"a.npy": _stroke(4, 0, d=7), "b.npy": _stroke(4, 1, d=6), "c.npy": _stroke(4, 2, d=7)})


def _ragged_npz(tmp_path):
    np.savez(tmp_path / "strokes.npz", a=_stroke(4, 0, d=7), b=_stroke(4, 1, d=7), c=_stroke(4, 2, d=6))
    return tmp_path / "strokes.npz"


def _two_ragged(tmp_path):
    return _folder(tmp_path, {"a.npy": _stroke(4, 0, d=7), "b.npy": _stroke(4, 1, d=6), "c.npy": _stroke(4, 2, d=5)})


def _one_point_npz(tmp_path):
    np.savez(tmp_path / "strokes.npz", a=_stroke(4, 0), tap=_stroke(1, 1))
    return tmp_path / "strokes.npz"


def _empty_npz_demonstration(tmp_path):
    np.savez(tmp_path / "strokes.npz", a=_stroke(4, 0), b=np.zeros((0, 3)))
    return tmp_path / "strokes.npz"


def _one_point_csv(tmp_path):
    (tmp_path / "strokes.csv").write_text("demo,q0,q1\na,1,2\na,3,4\nb,5,6\n")
    return tmp_path / "strokes.csv"


def _nan_folder(tmp_path):
    stroke = _stroke(6, 1)
    stroke[4, 2] = np.nan
    return _folder(tmp_path, {"a.npy": _stroke(4, 0), "b.npy": stroke})


def _inf_npz(tmp_path):
    stroke = _stroke(6, 1)
    stroke[2, 0] = np.inf
    np.savez(tmp_path / "strokes.npz", a=_stroke(4, 0), b=stroke)
    return tmp_path / "strokes.npz"


def _nan_csv(tmp_path):
    (tmp_path / "strokes.csv").write_text("demonstration,q0,q1\na,1,2\na,3,4\nb,5,6\nb,nan,8\n")
    return tmp_path / "strokes.csv"


def _empty_folder(tmp_path):
    (tmp_path / "demos").mkdir()
    return tmp_path / "demos"


def _folder_without_arrays(tmp_path):
    folder = tmp_path / "demos"
    folder.mkdir()
    (folder / "a.txt").write_text("1 2 3\n")
    (folder / "b.json").write_text("[]")
    return folder


def _corrupt_npy_in_folder(tmp_path):
    folder = _folder(tmp_path, {"a.npy": _stroke(4, 0)})
    (folder / "b.npy").write_bytes(np.lib.format.MAGIC_PREFIX + b"\x01\x00garbage")
    return folder


def _corrupt_npz(tmp_path):
    np.savez(tmp_path / "strokes.npz", a=_stroke(40, 0), b=_stroke(40, 1))
    raw = (tmp_path / "strokes.npz").read_bytes()
    (tmp_path / "strokes.npz").write_bytes(raw[: len(raw) // 2])
    return tmp_path / "strokes.npz"


def _object_npz(tmp_path):
    np.savez(tmp_path / "strokes.npz", a=_stroke(4, 0), b=np.array([_Exploit(str(tmp_path / SIDE_EFFECT))]))
    return tmp_path / "strokes.npz"


def _object_npy_in_folder(tmp_path):
    folder = _folder(tmp_path, {"a.npy": _stroke(4, 0)})
    np.save(folder / "b.npy", np.array([_Exploit(str(tmp_path / SIDE_EFFECT))], dtype=object), allow_pickle=True)
    return folder


def _pickle_as_npz(tmp_path):
    with open(tmp_path / "strokes.npz", "wb") as handle:
        pickle.dump(_Exploit(str(tmp_path / SIDE_EFFECT)), handle)
    return tmp_path / "strokes.npz"


def _no_arrays_npz(tmp_path):
    np.savez(tmp_path / "strokes.npz", meta=np.array("{}"))
    return tmp_path / "strokes.npz"


def _one_d_demonstration(tmp_path):
    np.savez(tmp_path / "strokes.npz", a=_stroke(4, 0), b=np.linspace(0, 1, 5))
    return tmp_path / "strokes.npz"


def _model_npz(tmp_path):
    header = {"format": "learned-constraints-model", "format_version": 1, "kind": "ecomann"}
    np.savez(tmp_path / "model.npz", meta=np.array(json.dumps(header)), w0=np.ones((3, 3)))
    return tmp_path / "model.npz"


def _id_column_in_folder(tmp_path):
    folder = _folder(tmp_path, {"a.npy": _stroke(4, 0, d=2)})
    (folder / "b.csv").write_text("demonstration,q0,q1\nb,1,2\nb,3,4\n")
    return folder


def _ragged_csv_rows(tmp_path):
    (tmp_path / "strokes.csv").write_text("demo,q0,q1\na,1,2\na,3,4\nb,5\nb,6,7\n")
    return tmp_path / "strokes.csv"


def _word_in_a_plain_csv(tmp_path):
    (tmp_path / "points.csv").write_text("1,2,3\n4,5,6\nseven,8,9\n")
    return tmp_path / "points.csv"


def _word_in_a_joint_column(tmp_path):
    (tmp_path / "strokes.csv").write_text("demo,q0,q1\na,1,2\na,3,four\n")
    return tmp_path / "strokes.csv"


def _unnamed_row(tmp_path):
    (tmp_path / "strokes.csv").write_text("demo,q0,q1\na,1,2\na,3,4\n,5,6\n")
    return tmp_path / "strokes.csv"


def _binary_csv(tmp_path):
    (tmp_path / "strokes.csv").write_bytes(b"\xff\xfe\x00\x81\x00garbage")
    return tmp_path / "strokes.csv"


BAD_CASES = [
    (
        _ragged_folder,
        InvalidData,
        r"Demonstration 'b\.npy' in '.*demos' has 6 columns, the others 7\. Give every demonstration the same joints",
    ),
    (_ragged_npz, InvalidData, r"Demonstration 'c' in '.*strokes\.npz' has 6 columns, the others 7\."),
    (_two_ragged, InvalidData, r"Demonstration 'b\.npy' in .* has 6 columns, most others 7\."),
    (
        _one_point_npz,
        InvalidData,
        r"Demonstration 'tap' in '.*strokes\.npz' has 1 point\(s\); a demonstration is a sequence of at least 2 "
        r"configurations\. Remove it, or record more of it\.",
    ),
    (_empty_npz_demonstration, InvalidData, r"Demonstration 'b' in .* has 0 point\(s\)"),
    (_one_point_csv, InvalidData, r"Demonstration 'b' in '.*strokes\.csv' has 1 point\(s\).*Remove its rows"),
    (
        _nan_folder,
        InvalidData,
        r"Demonstration 'b\.npy' in '.*demos' contains NaN or inf in 1 row\(s\) \(first: row 4\)\. Remove or repair",
    ),
    (_inf_npz, InvalidData, r"Demonstration 'b' in .* contains NaN or inf in 1 row\(s\) \(first: row 2\)"),
    (
        _nan_csv,
        InvalidData,
        r"'.*strokes\.csv' contains NaN or inf in 1 row\(s\) \(first: line 5, demonstration 'b'\)\. Remove or repair",
    ),
    (_empty_folder, CheckpointError, r"Folder '.*demos' is empty\. Put one \.npy or \.csv file per demonstration"),
    (
        _folder_without_arrays,
        CheckpointError,
        r"Folder '.*demos' has no \.npy or \.csv files \(it holds a\.txt, b\.json\)\. Put one \.npy or \.csv",
    ),
    (_corrupt_npy_in_folder, CheckpointError, r"Cannot read data file '.*b\.npy': .*Is it corrupt or truncated\?"),
    (_corrupt_npz, CheckpointError, r"Cannot read data file '.*strokes\.npz': .*Is it corrupt or truncated\?"),
    (
        _object_npz,
        InvalidData,
        r"Demonstration 'b' in '.*strokes\.npz' is an object array, which is never loaded.*Save numeric arrays",
    ),
    (_object_npy_in_folder, InvalidData, r"'.*b\.npy' holds an object array, which is never loaded.*np\.save"),
    (_pickle_as_npz, CheckpointError, r"Cannot read data file '.*strokes\.npz'"),
    (_no_arrays_npz, InvalidData, r"'.*strokes\.npz' holds no arrays\. Save one \(T_i, d\) array per demonstration"),
    (_one_d_demonstration, InvalidData, r"Demonstration 'b' in '.*strokes\.npz' must be 2-D with shape \(N, d\)"),
    (_model_npz, CheckpointError, r"'.*model\.npz' is a learned-constraints model, not data\."),
    (_id_column_in_folder, InvalidData, r"'.*b\.csv' has a first column naming demonstrations, but in a folder"),
    (
        _ragged_csv_rows,
        CheckpointError,
        r"Cannot read data file '.*strokes\.csv': line 4 \(demonstration 'b'\) has 2 values, line 2 has 3\.",
    ),
    (
        _word_in_a_plain_csv,
        CheckpointError,
        r"line 3, column 1 \('seven'\) is not a number\. If the first column names the demonstration, head it",
    ),
    (_word_in_a_joint_column, CheckpointError, r"line 3 \(demonstration 'a'\), column 3 \('four'\) is not a number\.$"),
    (_unnamed_row, InvalidData, r"'.*strokes\.csv' line 4 names no demonstration in its first column"),
    (_binary_csv, CheckpointError, r"Cannot read data file '.*strokes\.csv'.*Is it a text \.csv\?"),
]


@pytest.mark.parametrize("make, error, match", BAD_CASES, ids=[case[0].__name__.strip("_") for case in BAD_CASES])
def test_bad_demonstrations_are_refused_in_one_line_naming_the_file(make, error, match, tmp_path):
    path = make(tmp_path)
    with pytest.raises(error, match=match) as raised:
        read_demonstrations(path)
    assert "\n" not in str(raised.value)
    assert not (tmp_path / SIDE_EFFECT).exists(), "read_demonstrations executed code from a pickle"


def test_a_missing_path_says_it_does_not_exist(tmp_path):
    with pytest.raises(CheckpointError, match=r"'.*no_such_demos' does not exist"):
        read_demonstrations(tmp_path / "no_such_demos")
