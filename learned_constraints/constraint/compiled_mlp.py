"""Numba-compiled constraint callbacks: h and its Jacobian at one point, Newton, batches.

OMPL calls a constraint about 10^5 times per solve, one point at a time, so the cost of a call is
what matters (``benchmarks/constraint_speed.py`` measures it). A compiled constraint is a jitted
``evaluate(x (d,), h_out (l,), J_out (l, d), floats, ints)`` that writes h and dh/dx at one point
for the model packed in ``floats`` and ``ints`` (:mod:`learned_constraints.constraint.packed_arrays`),
and the kernels around it that a
:class:`~learned_constraints.constraint.learned_constraint.LearnedConstraint` calls: ``function``
and ``jacobian`` with a one-point cache (OMPL's Newton always asks for J at the x of the preceding
``function`` call), ``project``, the whole Newton projection in one call (the project's one rule,
:func:`learned_constraints.newton.point.project_point`), and ``evaluate_many`` for batches.

The kernels are compiled once per kind of ``evaluate``, never per model, since the weights are
arguments: a tanh MLP (:func:`mlp_evaluate`: forward, then reverse mode over the l outputs; tanh
as ``1 - 2 / (exp(2 z) + 1)``, cheaper than ``np.tanh`` in numba and the same to float64
rounding), a tanh MLP of a robot's kinematic features (:func:`mlp_kernels` with ``features``), a
function of the features known in closed form (:func:`feature_function_kernels`), or any jitted
``evaluate`` defined at the top level of a module (:func:`evaluator_kernels`, e.g. the VAE's).
Each kind's kernels are written as a module to :func:`kernel_cache_folder` and compiled from it
ahead of time into an extension module beside it (:mod:`.ahead_of_time`), so only the first process
on a machine compiles them, and later processes call them without starting numba (see
``tests/learned_constraints/test_compiled_mlp.py``). Without a C compiler they are numba's
just-in-time kernels, from numba's cache beside the module. The module holds the digests of the code
it calls (:func:`jitted_source_digests`), and its name numba's version and the CPU
(:func:`~.ahead_of_time.build_key`), so that a change of either compiles it afresh. The cache is
this machine's own; a checkpoint never carries code.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import CodeType

import numba
import numpy as np
from filelock import FileLock
from numba import types
from numba.core.dispatcher import Dispatcher

from ..atomic_files import atomic_write
from ..exceptions import DimensionMismatch, InvalidData, InvalidOption
from ..newton.point import project_point
from ..newton.rule import MAX_HALVINGS, RIDGE
from .ahead_of_time import build_extension, build_key, extension_path, import_extension
from .packed_arrays import (
    float_cube,
    float_matrix,
    float_vector,
    int_matrix,
    int_vector,
    pack_arrays,
    slot_count,
    slot_shape,
)

OK = 0
"""Kernel status: success (``project``: converged)."""
NOT_CONVERGED = 1
"""Kernel status of ``project``: the iteration limit was reached or no step could reduce h."""
NONFINITE_INPUT = 2
"""Kernel status: the state contains NaN or inf."""
NONFINITE_OUTPUT = 3
"""Kernel status: the model returned NaN or inf at a finite state."""
WRONG_SHAPE = 4
"""Kernel status: the state or output buffer does not have the constraint's shape."""

Layers = Sequence[tuple[np.ndarray, np.ndarray]]
"""A tanh MLP as ``[(W_1 (n_1, d), b_1 (n_1,)), ..., (W_L (l, n_{L-1}), b_L (l,))]``."""


@dataclass(frozen=True)
class CompiledEvaluator:
    """A jitted constraint evaluator for one point, and the model it evaluates.

    Attributes:
        ambient_dim: d, the ambient dimension.
        codim: l, the number of constraints.
        evaluate: numba function ``evaluate(x (d,), h_out (l,), J_out (l, d), floats, ints)``
            writing h(x) and dh/dx in place (C-contiguous float64 buffers) for the model in
            ``floats`` and ``ints``; defined at the top level of a module.
        floats: The model's float64 array (:func:`~learned_constraints.constraint.packed_arrays.pack_arrays`).
        ints: The model's int64 array.
    """

    ambient_dim: int
    codim: int
    evaluate: Callable
    floats: np.ndarray
    ints: np.ndarray


@dataclass(frozen=True)
class ConstraintKernels:
    """The jitted callbacks of a compiled constraint; each returns a status code (``OK``, ...).

    ``cache_x`` (d,), ``cache_h`` (l,) and ``cache_J`` (l, d) are the caller's C-contiguous
    buffers holding the last point evaluated, of the evaluator's d and l; fill ``cache_x`` with
    NaN to start empty. ``floats`` and ``ints`` are the evaluator's (:class:`CompiledEvaluator`).

    Attributes:
        function: ``function(x (d,), out (l,), cache_x, cache_h, cache_J, floats, ints) -> status``.
        jacobian: ``jacobian(x (d,), out (l, d), cache_x, cache_h, cache_J, floats, ints) -> status``.
        project: ``project(x (d,), tolerance, max_iterations, cache_x, cache_h, cache_J, floats, ints)
            -> status``, the Newton projection of :mod:`learned_constraints.newton.rule` (at most
            ``max_iterations`` minimum-norm steps while ||h|| > tolerance, each halved up to
            ``MAX_HALVINGS`` times while it does not reduce ||h||; OK iff ||h|| <= tolerance),
            modifying ``x`` in place, by :func:`~learned_constraints.newton.point.project_point`.
        evaluate_many: ``evaluate_many(X (N, d), H_out (N, l), J_out (N, l, d), floats, ints) -> row``:
            h and J at every row of X (C-contiguous float64), NaN rows where X has NaN or inf;
            returns -1, or the first row where the constraint itself gave NaN or inf (later rows unset).
    """

    function: Callable
    jacobian: Callable
    project: Callable
    evaluate_many: Callable


def check_mlp_layers(layers: Layers) -> list[tuple[np.ndarray, np.ndarray]]:
    """Validate the layers of a tanh MLP and return them as C-contiguous float64 copies.

    Args:
        layers: See :data:`Layers`.

    Returns:
        ``[(W (out, in), b (out,)), ...]``.

    Raises:
        InvalidData: No layers, a weight that is not 2-D, a bias of the wrong length, NaN or inf.
        DimensionMismatch: A layer's input size differs from the previous layer's output size.
    """
    checked = []
    if len(layers) == 0:
        raise InvalidData("A tanh MLP needs at least one layer (W, b); got none.")
    for index, (weight, bias) in enumerate(layers):
        weight = np.ascontiguousarray(weight, dtype=np.float64)
        bias = np.ascontiguousarray(bias, dtype=np.float64)
        if weight.ndim != 2 or bias.shape != (weight.shape[0],):
            raise InvalidData(
                f"Layer {index}: expected W of shape (out, in) and b of shape (out,); got W {weight.shape}, "
                f"b {bias.shape}."
            )
        if checked and weight.shape[1] != checked[-1][0].shape[0]:
            raise DimensionMismatch(
                f"Layer {index} takes {weight.shape[1]} inputs, but layer {index - 1} has "
                f"{checked[-1][0].shape[0]} outputs."
            )
        if not (np.isfinite(weight).all() and np.isfinite(bias).all()):
            raise InvalidData(f"Layer {index} contains NaN or inf weights; the model is broken, retrain it.")
        checked.append((weight.copy(), bias.copy()))
    return checked


def mlp_arrays(layers: Layers) -> list[np.ndarray]:
    """The arrays :func:`mlp_layers_evaluate` reads, three slots per layer: W (out, in), its
    transpose (the forward pass reads a column of W as a row of W^T) and b (out,).

    Raises:
        InvalidData, DimensionMismatch: See :func:`check_mlp_layers`.
    """
    return [array for weight, bias in check_mlp_layers(layers) for array in (weight, weight.T.copy(), bias)]


MLP_FASTMATH = {"contract"}
"""numba's ``fastmath`` flags of the MLP's evaluation: multiplies and adds may fuse (FMA), nothing
else (no reassociation, NaN and inf kept), so h and J agree with the plain loops to float64
rounding."""


@numba.njit(cache=True, fastmath=MLP_FASTMATH)
def mlp_layers_evaluate(x, h_out, J_out, floats, ints, first_slot):
    """h and dh/dx at x of the tanh MLP whose layers are the slots from ``first_slot`` on, in the
    layout of :func:`mlp_arrays`.

    Every loop nest runs its innermost loop along a contiguous row, accumulating into a vector
    (``z[i] += WT[j, i] * x[j]``) rather than into one sum: independent accumulators that the
    compiler vectorises, where a single running sum is one chain of dependent additions. Reverse
    mode runs for all l outputs at once: G = dh/d(input of layer k), shape (l, n_in)."""
    n_layers = (slot_count(ints) - first_slot) // 3
    width = x.shape[0]
    for k in range(n_layers):
        width = max(width, slot_shape(ints, first_slot + 3 * k)[0])
    activations = np.empty((n_layers, width))
    z = np.empty(width)
    for k in range(n_layers):
        transposed = float_matrix(floats, ints, first_slot + 3 * k + 1)
        bias = float_vector(floats, ints, first_slot + 3 * k + 2)
        n_in, n_out = transposed.shape
        for i in range(n_out):
            z[i] = bias[i]
        for j in range(n_in):
            v = x[j] if k == 0 else activations[k - 1, j]
            for i in range(n_out):
                z[i] += transposed[j, i] * v
        if k == n_layers - 1:
            for i in range(n_out):
                h_out[i] = z[i]
        else:
            for i in range(n_out):
                activations[k, i] = 1.0 - 2.0 / (np.exp(2.0 * z[i]) + 1.0)
    codim = h_out.shape[0]
    G = np.zeros((codim, width))
    H = np.empty((codim, width))
    for r in range(codim):
        G[r, r] = 1.0
    for k in range(n_layers - 1, -1, -1):
        weight = float_matrix(floats, ints, first_slot + 3 * k)
        n_out, n_in = weight.shape
        for r in range(codim):
            for j in range(n_in):
                H[r, j] = 0.0
            for i in range(n_out):
                g = G[r, i]
                for j in range(n_in):
                    H[r, j] += g * weight[i, j]
            if k > 0:
                for j in range(n_in):
                    a = activations[k - 1, j]
                    H[r, j] *= 1.0 - a * a
        G, H = H, G
    for r in range(codim):
        for j in range(x.shape[0]):
            J_out[r, j] = G[r, j]


@numba.njit(cache=True)
def mlp_evaluate(x, h_out, J_out, floats, ints):
    """``evaluate`` of a tanh MLP of x packed from :func:`mlp_arrays`."""
    mlp_layers_evaluate(x, h_out, J_out, floats, ints, 0)


_STATE_IN = types.Array(types.float64, 1, "A", readonly=True)
_STATE_INOUT = types.Array(types.float64, 1, "A")
_CACHE_1D = types.Array(types.float64, 1, "C")
_CACHE_2D = types.Array(types.float64, 2, "C")
_FLOATS_IN = types.Array(types.float64, 1, "C", readonly=True)
_INTS_IN = types.Array(types.int64, 1, "C", readonly=True)
_CACHE_BUFFERS = (_CACHE_1D, _CACHE_1D, _CACHE_2D)

KERNEL_SIGNATURES = {
    "function": types.int64(_STATE_IN, types.Array(types.float64, 1, "A"), *_CACHE_BUFFERS, _FLOATS_IN, _INTS_IN),
    "jacobian": types.int64(_STATE_IN, types.Array(types.float64, 2, "A"), *_CACHE_BUFFERS, _FLOATS_IN, _INTS_IN),
    "project": types.int64(_STATE_INOUT, types.float64, types.int64, *_CACHE_BUFFERS, _FLOATS_IN, _INTS_IN),
    "evaluate_many": types.int64(
        types.Array(types.float64, 2, "C", readonly=True), _CACHE_2D, types.Array(types.float64, 3, "C"),
        _FLOATS_IN, _INTS_IN,
    ),
}  # fmt: skip
"""The one signature each kernel of :class:`ConstraintKernels` is compiled for: a state (or an output)
may be any float64 view OMPL or numpy hands over; the cache buffers and packed arrays are C-contiguous."""
_SIGNATURES = KERNEL_SIGNATURES.items()

_KERNELS_SOURCE = """
@numba.njit(cache=CACHE)
def load(x, cache_x, cache_h, cache_J, floats, ints):
    same = True
    for i in range(cache_x.shape[0]):
        if x[i] != cache_x[i]:  # NaN in the cache (empty) never compares equal
            same = False
            break
    if same:
        return OK
    for i in range(cache_x.shape[0]):
        value = x[i]
        if not np.isfinite(value):
            cache_x[0] = np.nan
            return NONFINITE_INPUT
        cache_x[i] = value
    evaluate(cache_x, cache_h, cache_J, floats, ints)
    for r in range(cache_h.shape[0]):
        if not np.isfinite(cache_h[r]):
            cache_x[0] = np.nan
            return NONFINITE_OUTPUT
    return OK


@numba.njit(cache=CACHE)
def function(x, out, cache_x, cache_h, cache_J, floats, ints):
    if x.shape[0] != cache_x.shape[0] or out.shape[0] != cache_h.shape[0]:
        return WRONG_SHAPE
    status = load(x, cache_x, cache_h, cache_J, floats, ints)
    if status != OK:
        return status
    for r in range(cache_h.shape[0]):
        out[r] = cache_h[r]
    return OK


@numba.njit(cache=CACHE)
def jacobian(x, out, cache_x, cache_h, cache_J, floats, ints):
    d, l = cache_x.shape[0], cache_h.shape[0]
    if x.shape[0] != d or out.shape[0] != l or out.shape[1] != d:
        return WRONG_SHAPE
    status = load(x, cache_x, cache_h, cache_J, floats, ints)
    if status != OK:
        return status
    for r in range(l):
        for j in range(d):
            out[r, j] = cache_J[r, j]
    return OK


@numba.njit(cache=CACHE)
def project(x, tolerance, max_iterations, cache_x, cache_h, cache_J, floats, ints):
    if x.shape[0] != cache_x.shape[0]:
        return WRONG_SHAPE
    status = load(x, cache_x, cache_h, cache_J, floats, ints)
    if status != OK:
        return status
    converged = project_point(
        evaluate, floats, ints, cache_x, cache_h, cache_J, tolerance, max_iterations, MAX_HALVINGS, RIDGE
    )
    for j in range(cache_x.shape[0]):
        x[j] = cache_x[j]
    return OK if converged else NOT_CONVERGED


@numba.njit(cache=CACHE)
def evaluate_many(X, H, J, floats, ints):
    d, l = X.shape[1], H.shape[1]
    x = np.empty(d)
    for n in range(X.shape[0]):
        finite = True
        for i in range(d):
            x[i] = X[n, i]
            finite = finite and np.isfinite(x[i])
        if not finite:
            for r in range(l):
                H[n, r] = np.nan
                for i in range(d):
                    J[n, r, i] = np.nan
            continue
        evaluate(x, H[n], J[n], floats, ints)
        for r in range(l):
            if not np.isfinite(H[n, r]):
                return n
    return -1
"""
"""The callbacks around a one-point ``evaluate(x, h_out, J_out, floats, ints)`` (with ``load``,
which evaluates unless x is the cached point; the Newton projection is
:func:`~learned_constraints.newton.point.project_point`), written once and compiled in each
generated kernel module (:func:`_kernel_module_source`), which defines ``evaluate``."""

_KERNEL_CONSTANTS = {
    "CACHE": True, "MAX_HALVINGS": MAX_HALVINGS, "RIDGE": RIDGE, "OK": OK, "NOT_CONVERGED": NOT_CONVERGED,
    "NONFINITE_INPUT": NONFINITE_INPUT, "NONFINITE_OUTPUT": NONFINITE_OUTPUT, "WRONG_SHAPE": WRONG_SHAPE,
}  # fmt: skip
"""The constants a kernel module defines for :data:`_KERNELS_SOURCE`, written into its source."""

KERNEL_CACHE_VARIABLE = "LEARNED_CONSTRAINTS_CACHE"
"""Environment variable naming the folder of compiled kernels (default: ``~/.cache/learned-constraints``)."""


def kernel_cache_folder() -> Path:
    """Where generated kernel modules and numba's compiled code are kept (``$LEARNED_CONSTRAINTS_CACHE``)."""
    configured = os.environ.get(KERNEL_CACHE_VARIABLE)
    return Path(configured) if configured else Path.home() / ".cache" / "learned-constraints"


def _module_source(module_name: str) -> bytes:
    """The source file of an imported module, as bytes."""
    return Path(inspect.getsourcefile(sys.modules[module_name])).read_bytes()


def _global_names(code: CodeType) -> set[str]:
    """The global (and attribute) names a function's code uses, its nested code's included."""
    names = set(code.co_names)
    for constant in code.co_consts:
        if isinstance(constant, CodeType):
            names |= _global_names(constant)
    return names


def jitted_source_digests(functions: Iterable[Dispatcher]) -> dict[str, str]:
    """SHA-256 of the source of every module whose jitted code ``functions`` run, by module name.

    Follows the jitted functions that each function calls by a global name, transitively. numba's
    cache of a function notices changes to the function's own file only, not to the code it inlines
    or links from other files; a kernel whose cache key holds these digests does.

    Args:
        functions: numba-jitted functions.

    Returns:
        ``{module name: hex digest}``, sorted by module name.
    """
    digests: dict[str, str] = {}
    pending, seen = list(functions), set()
    while pending:
        function = pending.pop().py_func
        if function in seen:
            continue
        seen.add(function)
        if function.__module__ not in digests:
            digests[function.__module__] = hashlib.sha256(_module_source(function.__module__)).hexdigest()
        called = (function.__globals__.get(name) for name in _global_names(function.__code__))
        pending += [value for value in called if isinstance(value, Dispatcher)]
    return dict(sorted(digests.items()))


def _module_header(callees: list[Dispatcher]) -> list[str]:
    """The first lines of a generated kernel module: its imports, and the digests of the code it calls.

    The module imports the jitted functions it calls from other modules and holds the digests of
    their source (:func:`jitted_source_digests`), so that a change to that code gives a new module
    (and numba compiles it afresh) instead of a stale cached kernel.
    """
    callees = [project_point, *callees]
    return [
        '"""Generated by learned_constraints.constraint.compiled_mlp: one kind of OMPL kernels. Safe to delete."""',
        "import numba",
        "import numpy as np",
        "",
        *(f"from {callee.py_func.__module__} import {callee.py_func.__name__}" for callee in callees),
        "# numba's cache of this module does not notice changes to the code it calls; these digests do.",
        *(f"# {module}: {digest}" for module, digest in jitted_source_digests(callees).items()),
        "",
        *(f"{name} = {value!r}" for name, value in _KERNEL_CONSTANTS.items()),
    ]


def _check_top_level(function: Dispatcher, what: str) -> None:
    """A generated module imports ``function`` by its module and name: both must lead back to it."""
    if not isinstance(function, Dispatcher):
        raise InvalidOption(f"The {what} must be a numba-jitted function (numba.njit), got {function!r}.")
    module, name = function.py_func.__module__, function.py_func.__name__
    if getattr(sys.modules.get(module), name, None) is not function:
        raise InvalidOption(
            f"The {what} {module}.{name} is not defined at the top level of an importable module: the "
            "compiled kernels import it from there. Define it at module level (not in a function or __main__)."
        )


_VIEW_CALLS = {
    ("f", 1): "float_vector(floats, ints, {slot})",
    ("f", 2): "float_matrix(floats, ints, {slot})",
    ("f", 3): "float_cube(floats, ints, {slot})",
    ("i", 1): "int_vector(ints, {slot})",
    ("i", 2): "int_matrix(ints, {slot})",
}
"""How generated code reads a slot, by dtype kind and dimensions (:mod:`.packed_arrays`)."""
_VIEWS = [float_vector, float_matrix, float_cube, int_vector, int_matrix]


def _view_call(array: np.ndarray, slot: int) -> str:
    """The call that reads ``array``, packed in slot ``slot``, in generated code."""
    kind = "i" if np.issubdtype(array.dtype, np.integer) else "f"
    return _VIEW_CALLS[(kind, array.ndim)].format(slot=slot)


def _feature_evaluate_source(features, outer_call: str) -> list[str]:
    """``evaluate`` of a function of kinematic features: the chains are slots 0 to 8 (their views
    named after them), phi and dphi/dq by ``evaluate_point``, h and dh/dphi at phi by
    ``outer_call``, then J = dh/dphi dphi/dq. The same source for every robot."""
    chain = features.chain_arrays()
    views = [f"    {name} = {_view_call(array, slot)}" for slot, (name, array) in enumerate(chain.items())]
    return [
        f"FEATURES_PER_SITE = {features.n_features // len(features.site_names)}",
        "",
        "",
        "@numba.njit(cache=True)",
        "def evaluate(x, h_out, J_out, floats, ints):",
        *views,
        "    d, l = x.shape[0], h_out.shape[0]",
        "    n_features = FEATURES_PER_SITE * base_position.shape[0]",
        "    phi = np.empty(n_features)",
        "    phi_jacobian = np.empty((n_features, d))",
        "    outer_jacobian = np.empty((l, n_features))",
        f"    evaluate_point(x, phi, phi_jacobian, {', '.join(chain)})",
        f"    {outer_call}",
        "    for r in range(l):",
        "        for j in range(d):",
        "            s = 0.0",
        "            for k in range(n_features):",
        "                s += outer_jacobian[r, k] * phi_jacobian[k, j]",
        "            J_out[r, j] = s",
    ]


def _kernel_module_source(evaluate_lines: list[str], callees: list[Dispatcher]) -> str:
    """A self-contained module: the imports of ``callees``, ``evaluate`` and :data:`_KERNELS_SOURCE`."""
    return "\n".join(_module_header(callees) + ["", ""] + evaluate_lines) + "\n" + _KERNELS_SOURCE


_loaded_kernels: dict[str, tuple[Callable, ConstraintKernels]] = {}
"""The kernel modules of this process, by source: ``(evaluate, kernels)``."""


def _kernels_of_source(source: str) -> tuple[Callable, ConstraintKernels]:
    """``(evaluate, kernels)`` of a generated kernel module, compiled or loaded once per process."""
    if source not in _loaded_kernels:
        _loaded_kernels[source] = _cached_kernels(source)
    return _loaded_kernels[source]


def _jitted_kernels(namespace: dict, cache: bool) -> ConstraintKernels:
    """The kernels of a generated module's namespace compiled by numba just in time, each for its one
    signature (:data:`KERNEL_SIGNATURES`), with numba's disk cache or without."""
    jitted = {name: numba.njit([signature], cache=cache)(namespace[name].py_func) for name, signature in _SIGNATURES}
    return ConstraintKernels(**jitted)


def _cached_kernels(source: str) -> tuple[Callable, ConstraintKernels]:
    """``(evaluate, kernels)`` of a generated kernel module in the cache folder, the kernels from its
    extension module (:mod:`.ahead_of_time`), writing and building them first where missing.

    Only the first process that meets a kind of constraint on a machine builds it; a process that
    meets it while another builds it waits for that one (a file lock) and imports the result. Where
    no extension can be built (no C compiler), the kernels are numba's just-in-time ones, from its
    cache beside the module; where the folder cannot be written, they are compiled in memory.
    """
    name = "lc_kernels_" + hashlib.sha256(f"{source}\n# {build_key()}".encode()).hexdigest()[:32]
    folder = kernel_cache_folder()
    path = folder / f"{name}.py"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lock = FileLock(folder / f"{name}.lock")
        lock.acquire()
    except OSError:
        return _kernels_in_memory(source)
    try:
        try:
            if not path.is_file() or path.read_text() != source:
                with atomic_write(path, "w") as handle:
                    handle.write(source)
        except OSError:
            return _kernels_in_memory(source)
        module = _imported(name, path)  # cheap: its functions are compiled on first call only
        return module.evaluate, _extension_kernels(f"{name}_aot", folder, module)
    finally:
        lock.release()


def _extension_kernels(name: str, folder: Path, module) -> ConstraintKernels:
    """The kernels of ``module`` from its extension module ``name`` in ``folder``, built if missing
    (or unreadable); numba's just-in-time kernels, with a warning, where it cannot be built."""
    path = extension_path(folder, name)
    try:
        extension = import_extension(name, path) if path.is_file() else None
    except ImportError:  # a truncated or foreign file: build it again
        extension = None
    if extension is None:
        exports = {kernel: (getattr(module, kernel).py_func, signature) for kernel, signature in _SIGNATURES}
        try:
            build_extension(name, folder, module, exports)
        except Exception as error:  # noqa: BLE001 - numba, distutils and the C compiler raise many kinds
            warnings.warn(
                f"Could not compile the constraint kernels ahead of time ({type(error).__name__}: {error}); "
                "they run through numba's dispatcher instead, the same code, but every process then spends "
                "about a second starting numba. Install a C compiler (e.g. gcc) to build them.",
                RuntimeWarning,
                stacklevel=2,
            )
            return _jitted_kernels(vars(module), cache=True)
        extension = import_extension(name, path)
    return ConstraintKernels(**{kernel: getattr(extension, kernel) for kernel in KERNEL_SIGNATURES})


def _imported(name: str, path: Path):
    """The kernel module ``name`` at ``path``, imported once per process."""
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        # numba's cache finds a function's module by name when it loads the compiled code.
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    return module


def _kernels_in_memory(source: str) -> tuple[Callable, ConstraintKernels]:
    """The kernels of a generated module compiled in this process only (nothing cached)."""
    namespace: dict = {}
    exec(compile(source.replace("cache=True", "cache=False").replace("CACHE = True", "CACHE = False"),
                 "<constraint kernels>", "exec"), namespace)  # fmt: skip
    return namespace["evaluate"], _jitted_kernels(namespace, cache=False)


def mlp_kernels(layers: Layers, features=None) -> tuple[CompiledEvaluator, ConstraintKernels]:
    """Compiled evaluator and kernels of a tanh MLP.

    The kernels are those of every tanh MLP (of every robot's features, with ``features``):
    compiled on a machine's first use, then imported from :func:`kernel_cache_folder`; the weights
    are the evaluator's ``floats`` and ``ints``.

    Args:
        layers: The MLP (see :data:`Layers`).
        features: ``None`` (the MLP reads x), or the
            :class:`~learned_constraints.kinematic_features.KinematicFeatures` phi it reads: h(x) = MLP(phi(x)).

    Raises:
        InvalidData, DimensionMismatch: See :func:`check_mlp_layers`; with features, an MLP that
            does not take their n inputs.
    """
    network = mlp_arrays(layers)  # checks the layers
    n_inputs, codim = network[0].shape[1], network[-1].shape[0]
    if features is not None and n_inputs != features.n_features:
        raise DimensionMismatch(f"The MLP takes {n_inputs} inputs, but there are {features.n_features} features.")
    evaluate, kernels = _kernels_of_source(_mlp_module_source(features))
    arrays = network if features is None else [*features.chain_arrays().values(), *network]
    ambient_dim = n_inputs if features is None else features.ambient_dim
    floats, ints = pack_arrays(arrays)
    return CompiledEvaluator(ambient_dim, codim, evaluate, floats, ints), kernels


def _mlp_module_source(features=None) -> str:
    """The kernel module of every tanh MLP of x, or with ``features`` of every MLP of phi(q)."""
    if features is None:
        return _kernel_module_source(["evaluate = mlp_evaluate"], [mlp_evaluate])
    first_slot = len(features.chain_arrays())
    outer_call = f"mlp_layers_evaluate(phi, h_out, outer_jacobian, floats, ints, {first_slot})"
    return _feature_module_source(features, outer_call, mlp_layers_evaluate)


def feature_function_kernels(
    function: Dispatcher, parameters: np.ndarray, features, codim: int
) -> tuple[CompiledEvaluator, ConstraintKernels]:
    """Compiled evaluator and kernels of h(q) = function(phi(q), parameters), a constraint known in
    closed form on kinematic features (e.g. an end effector on a plane): the same one-callback
    kernels as a learned network's, compiled once per ``function`` (see :func:`mlp_kernels`).

    Args:
        function: A numba-jitted function defined at the top level of a module, called as
            ``function(phi (n,), parameters (p,), h_out (l,), dh_dphi_out (l, n))``; it writes h and
            dh/dphi in place.
        parameters: Its constants, shape (p,).
        features: The :class:`~learned_constraints.kinematic_features.KinematicFeatures` phi.
        codim: l, the number of constraints.

    Raises:
        InvalidOption: ``function`` is not a jitted function at the top level of a module.
    """
    _check_top_level(function, "feature function")
    parameters = np.ascontiguousarray(parameters, dtype=np.float64).reshape(-1)
    slot = len(features.chain_arrays())
    outer_call = f"{function.py_func.__name__}(phi, float_vector(floats, ints, {slot}), h_out, outer_jacobian)"
    evaluate, kernels = _kernels_of_source(_feature_module_source(features, outer_call, function))
    floats, ints = pack_arrays([*features.chain_arrays().values(), parameters])
    return CompiledEvaluator(features.ambient_dim, int(codim), evaluate, floats, ints), kernels


def _feature_module_source(features, outer_call: str, outer: Dispatcher) -> str:
    """The kernel module of ``outer_call`` (which calls ``outer`` on the slots after the chains) of phi(q)."""
    from ..kinematic_features import evaluate_point  # features given: the module is loaded already

    return _kernel_module_source(_feature_evaluate_source(features, outer_call), [evaluate_point, outer, *_VIEWS])


def evaluator_kernels(evaluator: CompiledEvaluator) -> ConstraintKernels:
    """The kernels around a model's own ``evaluate`` (e.g. the VAE's), compiled once per function.

    Raises:
        InvalidOption: ``evaluator.evaluate`` is not a jitted function at the top level of a module.
    """
    _check_top_level(evaluator.evaluate, "evaluate function")
    name = evaluator.evaluate.py_func.__name__
    return _kernels_of_source(_kernel_module_source([f"evaluate = {name}"], [evaluator.evaluate]))[1]
