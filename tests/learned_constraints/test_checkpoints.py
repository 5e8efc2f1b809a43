"""Checkpoints: atomic, self-describing, and never executing code when loaded."""

import json
import pickle

import numpy as np
import pytest

from learned_constraints import CheckpointError, load
from learned_constraints.checkpoints import read_checkpoint, save_checkpoint


def test_round_trip_keeps_arrays_and_meta(tmp_path):
    path = tmp_path / "m.npz"
    save_checkpoint(path, {"kind": "test", "hyper": {"a": 1}}, {"w": np.arange(6.0).reshape(2, 3)})
    meta, arrays = read_checkpoint(path)
    assert meta["kind"] == "test" and meta["hyper"] == {"a": 1}
    assert "torch" in meta["versions"]
    np.testing.assert_array_equal(arrays["w"], np.arange(6.0).reshape(2, 3))


class _Payload:
    def __reduce__(self):
        return (exec, ("import pathlib; pathlib.Path(__import__('os').environ['MARKER']).write_text('ran')",))


def test_crafted_pickle_is_refused_and_runs_nothing(tmp_path, monkeypatch):
    marker = tmp_path / "marker"
    monkeypatch.setenv("MARKER", str(marker))
    path = tmp_path / "evil.npz"
    # An npz whose 'meta' is an object array: loading it with pickle would run the payload.
    np.savez(path, meta=np.array([_Payload()], dtype=object))
    with pytest.raises(CheckpointError, match="Cannot read model file"):
        load(path)
    plain = tmp_path / "evil.pkl"
    plain.write_bytes(pickle.dumps(_Payload()))
    with pytest.raises(CheckpointError):
        load(plain)
    assert not marker.exists()


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", "Cannot read model file"),
        (b"PK\x03\x04 truncated zip", "Cannot read model file"),
    ],
)
def test_corrupt_files_are_refused(tmp_path, content, match):
    path = tmp_path / "bad.npz"
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match=match):
        load(path)


def test_foreign_npz_is_refused(tmp_path):
    path = tmp_path / "data.npz"
    np.savez(path, q=np.zeros((3, 3)))
    with pytest.raises(CheckpointError, match="not a learned-constraints model"):
        load(path)
    np.savez(path, meta=np.array(json.dumps({"format": "something-else"})))
    with pytest.raises(CheckpointError, match="not a learned-constraints model"):
        load(path)


def test_unknown_kind_and_missing_file(tmp_path):
    path = tmp_path / "m.npz"
    save_checkpoint(path, {"kind": "martian"}, {})
    with pytest.raises(CheckpointError, match="kind 'martian'"):
        load(path)
    with pytest.raises(CheckpointError, match="does not exist"):
        load(tmp_path / "missing.npz")


def test_failed_save_leaves_the_earlier_file(tmp_path):
    path = tmp_path / "m.npz"
    save_checkpoint(path, {"kind": "test"}, {"w": np.ones(3)})
    before = path.read_bytes()
    with pytest.raises(TypeError):
        save_checkpoint(path, {"kind": "test", "bad": object()}, {"w": np.zeros(3)})
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]
