"""Reading recorded demonstrations: a set of sequences of configurations, each (T_i, d).

An ``.npz`` with one array per demonstration (and no ``q``), a folder of ``.npy`` and ``.csv`` files
(one per demonstration), or a ``.csv`` whose first column names the demonstration; a single array
(a dataset of this project, a ``.npy``, a ``.csv`` of numbers) is one demonstration. No reader
unpickles: an object array is refused, never loaded.
"""

from __future__ import annotations

import csv
import json
import os
import re
import zipfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .checkpoints import FORMAT as MODEL_FORMAT
from .data_files import read_points
from .exceptions import CheckpointError, InvalidData, unknown_name_error
from .validation import check_samples

MIN_DEMONSTRATION_POINTS = 2
"""The fewest configurations a recorded demonstration may have."""

DEMONSTRATION_COLUMNS = ("demonstration", "demo", "id", "stroke")
"""Header names (any case) of a ``.csv`` column that names the demonstration of each row."""


@dataclass(frozen=True, eq=False)
class Demonstrations:
    """Configurations and the recorded demonstration each one came from.

    A single array (a dataset ``.npz``, a ``.npy``, a plain ``.csv``) is one demonstration named
    after its file: no grouping, which ``train`` passes to the estimator as ``demonstrations=None``.

    Attributes:
        points: Every configuration, shape (N, d), float64: an ``.npz``'s or a folder's
            demonstrations one after the other, a ``.csv``'s rows in the file's order.
        labels: The name of the demonstration each row came from, shape (N,), str.
        names: The demonstrations' names, in order (an ``.npz``'s array names, a folder's file
            names, a ``.csv``'s first-column values in order of appearance).
        meta: A dataset file's metadata; empty for anything else.
    """

    points: np.ndarray
    labels: np.ndarray
    names: tuple[str, ...]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        points = check_samples(self.points, name="points")
        labels = np.asarray(self.labels, dtype=str)
        if labels.shape != (points.shape[0],):
            raise InvalidData(f"labels must have shape ({points.shape[0]},), one per point; got {labels.shape}.")
        names = tuple(str(name) for name in self.names)
        if len(set(names)) != len(names) or set(labels.tolist()) != set(names):
            raise InvalidData("names must list each label once, in the demonstrations' order.")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "names", names)

    @property
    def n_demonstrations(self) -> int:
        """How many demonstrations there are."""
        return len(self.names)

    @property
    def n_points(self) -> int:
        """N, the number of configurations of all demonstrations together."""
        return self.points.shape[0]

    @property
    def ambient_dim(self) -> int:
        """d, the number of joints of every configuration."""
        return self.points.shape[1]

    def demonstration(self, name: str) -> np.ndarray:
        """The configurations of one demonstration, in recorded order, shape (T_i, d).

        Raises:
            UnknownName: No demonstration has this name.
        """
        if name not in self.names:
            raise unknown_name_error("demonstration", name, self.names)
        return self.points[self.labels == name]


def read_demonstrations(path: str | os.PathLike) -> Demonstrations:
    """Read recorded demonstrations, or a single array as one demonstration.

    Accepts: an ``.npz`` with one (T_i, d) array per demonstration and no ``q`` (in the archive's
    order; a ``meta`` string is ignored); a folder of ``.npy`` and ``.csv`` files, one
    demonstration each (in natural order of their names: ``demo2`` before ``demo10``); a ``.csv``
    whose first column names the demonstration (headed ``demonstration``, ``demo``, ``id`` or
    ``stroke``, or holding a non-numeric name in the first data row). A dataset ``.npz``, a ``.npy``
    or a ``.csv`` of numbers only is one demonstration named after its file.

    Returns:
        The points (N, d) with their demonstrations' names.

    Raises:
        CheckpointError: Missing, unreadable or foreign file; an empty folder or one without
            ``.npy``/``.csv`` files.
        InvalidData: A demonstration of the wrong shape, with NaN or inf, or of fewer than
            ``MIN_DEMONSTRATION_POINTS`` configurations; demonstrations of different d; an object array.
    """
    path = Path(path)
    if path.is_dir():
        return _read_folder(path)
    suffix = path.suffix.lower()
    if path.is_file() and suffix == ".npz" and not _is_dataset_archive(path):
        return _read_archive(path)
    if path.is_file() and suffix == ".csv":
        ids, X, lines = _read_csv(path)
        if ids is not None:
            return _group_rows(path, ids, X, lines)
        X = check_samples(X, name=f"the points in '{path.name}'")
        return Demonstrations(X, np.full(X.shape[0], path.name), (path.name,))
    X, meta = read_points(path)
    return Demonstrations(X, np.full(X.shape[0], path.name), (path.name,), meta)


def _is_dataset_archive(path: Path) -> bool:
    """Whether an ``.npz`` holds ``q`` (a dataset); ``False`` too when unreadable (the reader says why)."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            return "q" in archive.files
    except (OSError, ValueError, zipfile.BadZipFile, EOFError):
        return False


def _read_archive(path: Path) -> Demonstrations:
    """An ``.npz`` of one (T_i, d) array per demonstration."""
    arrays: dict[str, np.ndarray] = {}
    try:
        with np.load(path, allow_pickle=False) as archive:
            for name in archive.files:
                try:
                    array = archive[name]
                except ValueError as error:
                    if "allow_pickle" not in str(error):
                        raise
                    raise InvalidData(
                        f"Demonstration '{name}' in '{path}' is an object array, which is never loaded (it could "
                        "run code). Save numeric arrays, e.g. np.savez(path, name=np.asarray(q, dtype=float))."
                    ) from None
                if name == "meta" and array.ndim == 0:
                    _refuse_model(path, array)
                    continue
                arrays[name] = array
    except (InvalidData, CheckpointError):
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise CheckpointError(f"Cannot read data file '{path}': {error}. Is it corrupt or truncated?") from None
    if not arrays:
        raise InvalidData(
            f"'{path}' holds no arrays. Save one (T_i, d) array per demonstration, e.g. np.savez(path, a=q_a, b=q_b)."
        )
    return _join(path, {name: _check_demonstration(array, name, path) for name, array in arrays.items()})


def _refuse_model(path: Path, meta: np.ndarray) -> None:
    """A model file has a ``meta`` too: say it is a model, not data."""
    try:
        header = json.loads(str(meta))
    except (json.JSONDecodeError, ValueError):
        return
    if isinstance(header, dict) and header.get("format") == MODEL_FORMAT:
        raise CheckpointError(
            f"'{path}' is a learned-constraints model, not data. Pass a dataset, an (N, d) array or demonstrations."
        )


def _read_folder(path: Path) -> Demonstrations:
    """A folder of ``.npy``/``.csv`` files, one demonstration each."""
    entries = sorted((entry for entry in path.iterdir() if not entry.name.startswith(".")), key=_natural_key)
    files = [entry for entry in entries if entry.is_file() and entry.suffix.lower() in (".npy", ".csv")]
    if not entries:
        raise CheckpointError(f"Folder '{path}' is empty. Put one .npy or .csv file per demonstration in it.")
    if not files:
        shown = ", ".join(entry.name for entry in entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise CheckpointError(
            f"Folder '{path}' has no .npy or .csv files (it holds {shown}). "
            "Put one .npy or .csv file per demonstration in it."
        )
    arrays = {}
    for file in files:
        if file.suffix.lower() == ".npy":
            array = _load_npy(file)
        else:
            ids, array, _ = _read_csv(file)
            if ids is not None:
                raise InvalidData(
                    f"'{file}' has a first column naming demonstrations, but in a folder each file is one "
                    "demonstration. Drop that column, or pass the .csv itself as the data."
                )
        arrays[file.name] = _check_demonstration(array, file.name, path)
    return _join(path, arrays)


def _natural_key(entry: Path) -> list:
    """Sort ``demo2`` before ``demo10``."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", entry.name)] + [entry.name]


def _load_npy(path: Path) -> np.ndarray:
    try:
        return np.load(path, allow_pickle=False)
    except ValueError as error:
        if "allow_pickle" in str(error):
            raise InvalidData(
                f"'{path}' holds an object array, which is never loaded (it could run code). "
                "Save a numeric array, e.g. np.save(path, np.asarray(q, dtype=float))."
            ) from None
        raise CheckpointError(f"Cannot read data file '{path}': {error}. Is it corrupt or truncated?") from None
    except (OSError, EOFError) as error:
        raise CheckpointError(f"Cannot read data file '{path}': {error}. Is it corrupt or truncated?") from None


def _check_demonstration(array: np.ndarray, name: str, source: Path) -> np.ndarray:
    """One demonstration as (T_i, d) float64, finite, of at least ``MIN_DEMONSTRATION_POINTS`` rows."""
    X = check_samples(array, min_samples=0, name=f"Demonstration '{name}' in '{source}'")
    if X.shape[0] < MIN_DEMONSTRATION_POINTS:
        raise InvalidData(
            f"Demonstration '{name}' in '{source}' has {X.shape[0]} point(s); a demonstration is a sequence of at "
            f"least {MIN_DEMONSTRATION_POINTS} configurations. Remove it, or record more of it."
        )
    return X


def _join(source: Path, arrays: dict[str, np.ndarray]) -> Demonstrations:
    """Demonstrations of one d each, in order, into one :class:`Demonstrations`."""
    columns = Counter(array.shape[1] for array in arrays.values())
    if len(columns) > 1:
        first_d = next(iter(arrays.values())).shape[1]
        usual = max(columns, key=lambda d: (columns[d], d == first_d))
        odd = next(name for name, array in arrays.items() if array.shape[1] != usual)
        others = "the others" if len(columns) == 2 else "most others"
        raise InvalidData(
            f"Demonstration '{odd}' in '{source}' has {arrays[odd].shape[1]} columns, {others} {usual}. "
            "Give every demonstration the same joints, in the same order."
        )
    names = tuple(arrays)
    labels = np.concatenate([np.full(array.shape[0], name) for name, array in arrays.items()])
    return Demonstrations(np.concatenate(list(arrays.values())), labels, names)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_csv(path: Path) -> tuple[list[str] | None, np.ndarray, list[int]]:
    """A ``.csv``'s rows: ``(ids, X, lines)``.

    An optional header row (any field after the first not a number, or a first field named as in
    ``DEMONSTRATION_COLUMNS``) is skipped, and so are blank lines and ``#`` comments. The first
    column names the demonstrations when its header is one of ``DEMONSTRATION_COLUMNS`` or the first
    data row's first field is not a number; ``ids`` is then one name per row, else ``None``.

    Returns:
        ``ids``, the values ``X`` (N, d) float64, and each row's line number in the file (from 1).
    """
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            rows = [
                (line, [value.strip() for value in row])
                for line, row in enumerate(csv.reader(handle), start=1)
                if any(value.strip() for value in row) and not row[0].lstrip().startswith("#")
            ]
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise CheckpointError(f"Cannot read data file '{path}': {error}. Is it a text .csv?") from None
    if not rows:
        return None, np.zeros((0, 0)), []
    first = rows[0][1]
    header = first[0].lower() in DEMONSTRATION_COLUMNS or not all(_is_number(value) for value in first[1:])
    if len(first) == 1:
        header = not _is_number(first[0])
    id_column = header and first[0].lower() in DEMONSTRATION_COLUMNS
    if header:
        rows = rows[1:]
    if rows and not _is_number(rows[0][1][0]):
        id_column = True
    width = len(first)
    values, ids, lines = [], [], []
    for line, row in rows:
        where = f"line {line}" + (f" (demonstration '{row[0]}')" if id_column else "")
        if len(row) != width:
            raise CheckpointError(
                f"Cannot read data file '{path}': {where} has {len(row)} values, line {rows[0][0]} has {width}. "
                "Give every row the same columns."
            )
        if id_column:
            if not row[0]:
                raise InvalidData(f"'{path}' line {line} names no demonstration in its first column. Name it.")
            ids.append(row[0])
        numbers = row[1:] if id_column else row
        for column, value in enumerate(numbers, start=2 if id_column else 1):
            if not _is_number(value):
                hint = (
                    " If the first column names the demonstration, head it 'demonstration'."
                    if column == 1 and not id_column
                    else ""
                )
                raise CheckpointError(
                    f"Cannot read data file '{path}': {where}, column {column} ('{value}') is not a number.{hint}"
                )
        values.append([float(value) for value in numbers])
        lines.append(line)
    X = np.array(values, dtype=np.float64).reshape(len(values), width - int(id_column))
    return (ids if id_column else None), X, lines


def _group_rows(path: Path, ids: list[str], X: np.ndarray, lines: list[int]) -> Demonstrations:
    """A ``.csv`` with a demonstration column into :class:`Demonstrations` (rows kept in file order)."""
    labels = np.array(ids, dtype=str)
    names = tuple(dict.fromkeys(ids))
    finite = np.isfinite(X).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise InvalidData(
            f"'{path}' contains NaN or inf in {bad.size} row(s) (first: line {lines[bad[0]]}, demonstration "
            f"'{ids[bad[0]]}'). Remove or repair those rows."
        )
    counts = Counter(ids)
    short = next((name for name in names if counts[name] < MIN_DEMONSTRATION_POINTS), None)
    if short is not None:
        raise InvalidData(
            f"Demonstration '{short}' in '{path}' has {counts[short]} point(s); a demonstration is a sequence of at "
            f"least {MIN_DEMONSTRATION_POINTS} configurations. Remove its rows, or record more of it."
        )
    return Demonstrations(X, labels, names)
