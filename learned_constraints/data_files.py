"""Reading and writing sets of configurations: this project's dataset ``.npz``, ``.npy`` and ``.csv``.

A dataset file is an ``.npz`` with the points as ``q`` (N, d) and a JSON string ``meta`` holding at
least ``name``, ``ambient_dim``, ``codim``, ``kind`` (``equality`` or ``inequality``), ``seed`` and
what generated it. Plain ``.npy`` arrays (N, d) and ``.csv`` files of N rows are read too
(:func:`read_points`). Recorded demonstrations are read by :mod:`.demonstration_files`.
No reader unpickles: an object array is refused, never loaded.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .atomic_files import atomic_write
from .exceptions import CheckpointError, InvalidData
from .validation import check_samples

REQUIRED_META = ("name", "ambient_dim", "codim", "kind", "seed")


def write_dataset(path: str | os.PathLike, q: np.ndarray, meta: dict[str, Any]) -> None:
    """Write configurations and their metadata atomically.

    Args:
        path: Destination ``.npz``.
        q: Configurations, shape (N, d).
        meta: Must hold the keys of ``REQUIRED_META``.
    """
    q = check_samples(q, name="q")
    missing = [key for key in REQUIRED_META if key not in meta]
    if missing:
        raise InvalidData(f"Dataset metadata lacks {missing}.")
    if meta["ambient_dim"] != q.shape[1]:
        raise InvalidData(f"Metadata says d={meta['ambient_dim']} but q has {q.shape[1]} columns.")
    with atomic_write(path, "wb") as handle:
        np.savez(handle, q=q, meta=np.array(json.dumps(meta)))


def read_points(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, Any]]:
    """Read configurations from a dataset ``.npz``, a ``.npy`` (N, d) array or a ``.csv``.

    Returns:
        ``(X (N, d) float64, meta)``; ``meta`` is empty for ``.npy`` and ``.csv``.

    Raises:
        CheckpointError: Missing, unreadable or foreign file, or metadata disagreeing with the points.
        InvalidData: The points have the wrong shape, NaN or inf.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"Data file '{path}' does not exist. Generate one with `learned-constraints dataset`.")
    suffix = path.suffix.lower()
    meta: dict[str, Any] = {}
    try:
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as archive:
                if "q" not in archive.files:
                    raise CheckpointError(
                        f"'{path}' has no array 'q'; it is not a dataset of this project. "
                        "Pass a dataset .npz, a .npy (N, d) array or a .csv."
                    )
                X = archive["q"]
                if "meta" in archive.files:
                    meta = json.loads(str(archive["meta"]))
        elif suffix == ".npy":
            X = np.load(path, allow_pickle=False)
        elif suffix == ".csv":
            with warnings.catch_warnings():  # an empty file: check_samples says so, in one line
                warnings.filterwarnings("ignore", message="loadtxt: input contained no data")
                X = np.loadtxt(path, delimiter=",", ndmin=2)
        else:
            raise CheckpointError(
                f"Cannot read '{path}': unknown extension '{suffix}'. Use .npz (a dataset of this "
                "project), .npy (an (N, d) array) or .csv (N rows)."
            )
    except CheckpointError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as error:
        raise CheckpointError(f"Cannot read data file '{path}': {error}. Is it corrupt or truncated?") from None
    if not isinstance(meta, dict):
        raise CheckpointError(f"'{path}' has a 'meta' that is not a JSON object; it is not a dataset of this project.")
    X = check_samples(X, name=f"the points in '{path.name}'")
    if meta.get("ambient_dim", X.shape[1]) != X.shape[1]:
        raise CheckpointError(
            f"'{path}' is inconsistent: its metadata says d={meta['ambient_dim']} but q has {X.shape[1]} columns. "
            "Regenerate it with `learned-constraints dataset`."
        )
    return X, meta


def data_hash(X: np.ndarray) -> str:
    """SHA-256 of the points' float64 bytes (shape included): identifies a training set."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    digest = hashlib.sha256(str(X.shape).encode())
    digest.update(X.tobytes())
    return digest.hexdigest()
