"""A model's fitted state, declared once: the attributes ``fit`` learns, and how a checkpoint holds each.

A :class:`FittedState` lists a model's fitted attributes as :class:`Fitted` entries. From that one
list the model is saved (:meth:`FittedState.write`), loaded (:meth:`FittedState.read`), checked for
being fitted (:meth:`FittedState.missing`) and read for planning (the entries marked ``planning``).
An entry's ``kind`` says where its value lives in a checkpoint:

* ``ARRAY``: a numpy array, stored as the float64 array named like the attribute, or, ``in_table``,
  as a nested list in the ``fitted`` table (for arrays of a few numbers: each array of an ``.npz``
  costs about 0.1 ms to open);
* ``JSON``: a value in the metadata's ``fitted`` table under the attribute's name;
* ``NETWORK``: a tanh MLP, stored as its layer widths ``{"widths": [in, ..., out]}`` in the
  ``fitted`` table and one array of all its parameters, ``W_1`` (row by row), ``b_1``, ``W_2``, ...
  (one array, not two per layer: each array of an ``.npz`` costs a fraction of a millisecond to
  open); it reads as the list of ``(W (out, in), b (out,))`` pairs, which the estimator turns into a
  torch network and the planning view evaluates as it is;
* ``NESTED``: an object that saves itself: its ``to_checkpoint() -> (meta, arrays)`` goes to the
  ``fitted`` table and to arrays ``<name>/<key>``, its class's ``from_checkpoint(meta, arrays)`` reads
  them back.

Nothing here imports torch: classes named by ``type`` as ``"module:Class"`` are imported only when an
entry of theirs is read, so that the planning view reads its entries with numpy alone.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import import_module
from typing import Any

import numpy as np

ARRAY, JSON, NETWORK, NESTED = "array", "json", "network", "nested"
KINDS = (ARRAY, JSON, NETWORK, NESTED)
Layers = list[tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Fitted:
    """One fitted attribute of a model.

    Attributes:
        name: The attribute (trailing underscore), and its name in the checkpoint.
        kind: ``ARRAY``, ``JSON``, ``NETWORK`` or ``NESTED`` (module docstring).
        type: ``JSON``: ``int``, ``float``, ``str``, ``bool``, ``list`` or ``tuple`` (stored as a list), or
            ``"module:Class"`` of a class with ``to_json()`` and ``from_json(data)``. ``ARRAY``: ``float``,
            ``bool`` (stored as 0 and 1) or ``tuple`` (a tuple of equal-shape arrays, stored stacked).
            ``NESTED``: ``"module:Class"`` of a class with ``to_checkpoint()`` and ``from_checkpoint``.
        shape: ``ARRAY``: the expected shape, ``NETWORK``: its ``(inputs, outputs)``, from the values
            read before this one (and the model's parameters); ``None`` in it matches any size.
        optional: The value may be ``None`` (not stored); a checkpoint without the entry reads as ``None``.
        planning: The planning view (``lc.load_for_planning``) reads it.
        check: ``check(value, values)`` raises ValueError when the value disagrees with ``values`` (the
            ones read before it, and the parameters).
        in_table: ``ARRAY``: stored in the ``fitted`` table, not as an array of its own.
    """

    name: str
    kind: str
    type: Any = float
    shape: Callable[[Mapping[str, Any]], tuple] | None = None
    optional: bool = False
    planning: bool = False
    check: Callable[[Any, Mapping[str, Any]], None] | None = None
    in_table: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"Fitted {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}.")

    # -- writing ------------------------------------------------------------------------------
    def write(self, value: Any, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Put ``value`` into the checkpoint's ``fitted`` table ``meta`` and its ``arrays``."""
        if self.kind == JSON:
            meta[self.name] = None if value is None else _to_json(value, self.type)
        elif value is None:
            meta[self.name] = None
        elif self.kind == ARRAY:
            array = np.asarray(np.stack(value) if self.type is tuple else value, dtype=np.float64)
            if self.in_table:
                meta[self.name] = array.tolist()
            else:
                arrays[self.name] = array
        elif self.kind == NETWORK:
            meta[self.name], arrays[self.name] = pack_layers(layers_of(value))
        else:
            nested_meta, nested_arrays = value.to_checkpoint()
            meta[self.name] = nested_meta
            arrays.update(
                {f"{self.name}/{key}": np.asarray(array, dtype=np.float64) for key, array in nested_arrays.items()}
            )

    # -- reading ------------------------------------------------------------------------------
    def read(self, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], values: Mapping[str, Any]) -> Any:
        """This attribute's value from a checkpoint's ``fitted`` table and arrays.

        Raises:
            ValueError: The entry is missing (and not optional), malformed, of the wrong shape, or fails ``check``.
        """
        if self.kind == ARRAY and not self.in_table:
            value = None if self.name not in arrays else self._array(arrays[self.name], values)
        elif meta.get(self.name) is None:
            value = None
        elif self.kind == ARRAY:
            value = self._array(meta[self.name], values)
        elif self.kind == NETWORK:
            if self.name not in arrays:
                raise ValueError(f"the checkpoint has no '{self.name}' parameters")
            value = self._layers(meta[self.name], arrays[self.name], values)
        elif self.kind == JSON:
            value = _from_json(meta[self.name], self.type, self.name)
        else:
            prefix = f"{self.name}/"
            own = {key[len(prefix) :]: array for key, array in arrays.items() if key.startswith(prefix)}
            value = _resolve(self.type).from_checkpoint(meta[self.name], own)
        if value is None:
            if not self.optional:
                raise ValueError(f"the checkpoint has no '{self.name}'")
            return None
        if self.check is not None:
            self.check(value, values)
        return value

    def _array(self, stored: np.ndarray, values: Mapping[str, Any]) -> Any:
        array = np.asarray(stored)
        if array.dtype.kind not in "biuf":
            raise ValueError(f"{self.name} has dtype {array.dtype}, expected a real array")
        if self.in_table and not np.isfinite(array).all():  # the .npz arrays are checked on reading
            raise ValueError(f"{self.name} holds NaN or inf")
        if self.shape is not None:
            _check_shape(self.name, array.shape, self.shape(values))
        if self.type is bool:
            if not np.isin(array, (0, 1)).all():
                raise ValueError(f"{self.name} must hold only 0 and 1 (a mask)")
            return array.astype(bool)
        array = np.asarray(array, dtype=np.float64)
        return tuple(array) if self.type is tuple else array

    def _layers(self, table: Any, parameters: np.ndarray, values: Mapping[str, Any]) -> Layers:
        layers = unpack_layers(self.name, table, parameters)
        if self.shape is not None:
            expected = self.shape(values)
            found = (layers[0][0].shape[1], layers[-1][0].shape[0])
            if any(size is not None and size != got for size, got in zip(expected, found)):
                raise ValueError(
                    f"{self.name} maps {found[0]} inputs to {found[1]} outputs, expected {expected[0]} to {expected[1]}"
                )
        return layers


class FittedState:
    """A model's fitted attributes, in the order they are read (an entry's ``shape`` and ``check`` see the
    values of the entries before it)."""

    def __init__(self, *entries: Fitted) -> None:
        names = [entry.name for entry in entries]
        if len(set(names)) != len(names):
            raise ValueError(f"A fitted state names an attribute twice: {names}.")
        self.entries = entries

    @property
    def names(self) -> tuple[str, ...]:
        """The attribute names, in order."""
        return tuple(entry.name for entry in self.entries)

    def missing(self, model: object) -> list[str]:
        """The attributes ``model`` has not set (an unfitted model lacks them all)."""
        return [entry.name for entry in self.entries if not hasattr(model, entry.name)]

    def write(self, model: object) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """``model``'s fitted attributes as a checkpoint's ``fitted`` table and arrays."""
        meta: dict[str, Any] = {}
        arrays: dict[str, np.ndarray] = {}
        for entry in self.entries:
            entry.write(getattr(model, entry.name), meta, arrays)
        return meta, arrays

    def read(
        self, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], planning: bool = False
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """A checkpoint's parameters and fitted values: ``(params, {name: value})``, networks as their layers.

        Args:
            meta: The checkpoint's metadata, with its ``params`` (the model's ``get_params()``, which
                shapes and checks may use) and its ``fitted`` table.
            arrays: Its arrays.
            planning: Read only the entries the planning view uses.

        Raises:
            ValueError: An entry is missing, malformed or inconsistent; the message names it.
        """
        params, table = meta.get("params"), meta.get("fitted")
        for name, value in (("params", params), ("fitted", table)):
            if not isinstance(value, dict):
                raise ValueError(f"its '{name}' entry is {type(value).__name__}, expected a JSON object")
        values: dict[str, Any] = dict(params)
        fitted: dict[str, Any] = {}
        for entry in self.entries:
            if planning and not entry.planning:
                continue
            fitted[entry.name] = values[entry.name] = entry.read(table, arrays, values)
        return params, fitted

    def planning_values(self, model: object) -> dict[str, Any]:
        """The entries the planning view uses, from a fitted ``model``: networks as their layers."""
        return {
            entry.name: layers_of(getattr(model, entry.name)) if entry.kind == NETWORK else getattr(model, entry.name)
            for entry in self.entries
            if entry.planning
        }

    def networks(self) -> tuple[str, ...]:
        """The names of the ``NETWORK`` entries."""
        return tuple(entry.name for entry in self.entries if entry.kind == NETWORK)


def layers_of(network: Any) -> Layers:
    """A network's ``(W, b)`` pairs: a torch ``TanhMLP``'s ``numpy_weights()``, or the pairs themselves."""
    return network.numpy_weights() if hasattr(network, "numpy_weights") else list(network)


def pack_layers(layers: Layers) -> tuple[dict[str, list[int]], np.ndarray]:
    """A network's ``{"widths": [in, ..., out]}`` and all its parameters in one float64 array (see ``NETWORK``).

    Raises:
        ValueError: The layers do not chain (a weight of shape (out, in), a bias of shape (out,), each
            layer's input the previous one's output).
    """
    widths = [int(np.shape(layers[0][0])[1])] if layers else []
    for index, (weight, bias) in enumerate(layers):
        if np.ndim(weight) != 2 or np.shape(weight)[1] != widths[-1] or np.shape(bias) != (np.shape(weight)[0],):
            raise ValueError(
                f"layer {index} has a weight of shape {np.shape(weight)} and a bias of shape {np.shape(bias)}, "
                f"which do not follow a layer of {widths[-1]} outputs"
            )
        widths.append(int(np.shape(weight)[0]))
    parameters = [np.ravel(np.asarray(part, dtype=np.float64)) for layer in layers for part in layer]
    return {"widths": widths}, np.concatenate(parameters) if parameters else np.zeros(0)


def unpack_layers(name: str, table: Any, parameters: np.ndarray) -> Layers:
    """The ``(W, b)`` pairs of :func:`pack_layers`'s output (views of ``parameters``).

    Raises:
        ValueError: ``widths`` is not a list of at least two integers >= 1, or ``parameters`` does not
            hold exactly their weights and biases.
    """
    widths = table.get("widths") if isinstance(table, Mapping) else None
    if not (
        isinstance(widths, list)
        and len(widths) >= 2
        and all(isinstance(width, int) and not isinstance(width, bool) and width >= 1 for width in widths)
    ):
        raise ValueError(f"{name} has widths {widths!r}, expected a list of at least two integers >= 1")
    parameters = np.asarray(parameters, dtype=np.float64)
    expected = sum(n_out * (n_in + 1) for n_in, n_out in zip(widths[:-1], widths[1:]))
    if parameters.shape != (expected,):
        raise ValueError(
            f"{name} holds parameters of shape {parameters.shape}, expected ({expected},) for widths {widths}"
        )
    layers, start = [], 0
    for n_in, n_out in zip(widths[:-1], widths[1:]):
        weight = parameters[start : start + n_out * n_in].reshape(n_out, n_in)
        bias = parameters[start + n_out * n_in : start + n_out * (n_in + 1)]
        layers.append((weight, bias))
        start += n_out * (n_in + 1)
    return layers


def _check_shape(name: str, shape: tuple[int, ...], expected: tuple) -> None:
    if len(shape) != len(expected) or any(size is not None and size != got for size, got in zip(expected, shape)):
        sizes = ", ".join("*" if size is None else str(size) for size in expected)
        raise ValueError(f"{name} has shape {shape}, expected ({sizes}{',' if len(expected) == 1 else ''})")


def _resolve(path: str) -> type:
    """The class ``"module:Class"`` names."""
    module, _, name = path.partition(":")
    return getattr(import_module(module), name)


def _to_json(value: Any, kind: Any) -> Any:
    if isinstance(kind, str):
        return value.to_json()
    if kind in (list, tuple):
        return list(value)
    return kind(value)


_JSON_TYPES = {int: (int,), float: (int, float), str: (str,), bool: (bool,), list: (list,), tuple: (list,)}
"""The JSON types each declared ``type`` accepts (JSON has no tuples; an int is a float)."""


def _from_json(data: Any, kind: Any, name: str) -> Any:
    if isinstance(kind, str):
        return _resolve(kind).from_json(data)
    accepted = _JSON_TYPES[kind]
    if not isinstance(data, accepted) or (kind is not bool and isinstance(data, bool)):
        raise ValueError(f"{name} holds {data!r}, expected a JSON {accepted[-1].__name__}")
    return kind(data)


__all__ = ["ARRAY", "JSON", "NESTED", "NETWORK", "Fitted", "FittedState", "layers_of", "pack_layers", "unpack_layers"]
