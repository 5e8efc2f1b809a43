"""Compiled constraint callbacks: h and its Jacobian at one point, Newton, batches.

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
arguments: a tanh MLP (:func:`~.mlp_evaluation.mlp_evaluate`), a tanh MLP of a robot's kinematic
features (:func:`mlp_kernels` with ``features``), a function of the features known in closed form
(:func:`feature_function_kernels`), or any jitted ``evaluate`` defined at the top level of a module
(:func:`evaluator_kernels`, e.g. the VAE's). Each kind's kernels are written as a module to
:func:`kernel_cache_folder` and compiled from it ahead of time into an extension module beside it
(:mod:`.ahead_of_time`), so only the first process on a machine compiles them; later processes
import them and call them without importing numba (see ``tests/learned_constraints/test_compiled_mlp.py``):
this module names the jitted code a kernel module calls (:class:`JittedFunction`) instead of
importing it. Without a C compiler the kernels are numba's just-in-time ones, from numba's cache
beside the module. A kernel module's name holds the digests of the source of the code it calls
(:data:`JITTED_CODE_DEPENDENCIES`), numba's version and the CPU (:func:`~.ahead_of_time.build_key`),
so that a change of any compiles it afresh. The cache is this machine's own; a checkpoint never
carries code.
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
from typing import NamedTuple

import numpy as np
from filelock import FileLock

from ..atomic_files import atomic_write
from ..exceptions import DimensionMismatch, InvalidData, InvalidOption
from ..newton.rule import MAX_HALVINGS, RIDGE
from .ahead_of_time import build_extension, build_key, extension_path, import_extension
from .packed_arrays import pack_arrays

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
class PackedModel:
    """A model as the compiled kernels take it.

    Attributes:
        ambient_dim: d, the ambient dimension.
        codim: l, the number of constraints.
        floats: The model's float64 array (:func:`~learned_constraints.constraint.packed_arrays.pack_arrays`).
        ints: The model's int64 array.
    """

    ambient_dim: int
    codim: int
    floats: np.ndarray
    ints: np.ndarray


@dataclass(frozen=True)
class CompiledEvaluator(PackedModel):
    """A jitted constraint evaluator for one point, and the model it evaluates.

    Attributes:
        evaluate: numba function ``evaluate(x (d,), h_out (l,), J_out (l, d), floats, ints)``
            writing h(x) and dh/dx in place (C-contiguous float64 buffers) for the model in
            ``floats`` and ``ints``; defined at the top level of a module.
    """

    evaluate: Callable


@dataclass(frozen=True)
class ConstraintKernels:
    """The jitted callbacks of a compiled constraint; each returns a status code (``OK``, ...).

    ``cache_x`` (d,), ``cache_h`` (l,) and ``cache_J`` (l, d) are the caller's C-contiguous
    buffers holding the last point evaluated, of the evaluator's d and l; fill ``cache_x`` with
    NaN to start empty. ``floats`` and ``ints`` are the model's (:class:`PackedModel`).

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
        within_bounds: ``within_bounds(x (d,), lower (d,), upper (d,)) -> 1 or 0``: whether
            lower <= x <= upper (for one OMPL state, cheaper than numpy's reductions).
        pull_toward_nearest_sample: ``pull_toward_nearest_sample(x (d,), samples (N, d), reach, out (d,))
            -> row``: ``out = s + min(1, reach / ||x - s||) (x - s)`` for s the row of samples nearest x,
            found by one scan (for one OMPL state, cheaper than a KD-tree query); returns its row.
    """

    function: Callable
    jacobian: Callable
    project: Callable
    evaluate_many: Callable
    within_bounds: Callable
    pull_toward_nearest_sample: Callable


class JittedFunction(NamedTuple):
    """A numba function defined at the top level of a module, by name: what a generated kernel module
    imports, without this module importing it (or numba)."""

    module: str
    name: str


PROJECT_POINT = JittedFunction("learned_constraints.newton.point", "project_point")
MLP_EVALUATE = JittedFunction("learned_constraints.constraint.mlp_evaluation", "mlp_evaluate")
MLP_LAYERS_EVALUATE = JittedFunction("learned_constraints.constraint.mlp_evaluation", "mlp_layers_evaluate")
EVALUATE_POINT = JittedFunction("learned_constraints.compiled_kinematics", "evaluate_point")
_VIEWS = [
    JittedFunction("learned_constraints.constraint.packed_views", name)
    for name in ("float_vector", "float_matrix", "float_cube", "int_vector", "int_matrix")
]

JITTED_CODE_DEPENDENCIES = {
    "learned_constraints.newton.point": (),
    "learned_constraints.constraint.packed_views": ("learned_constraints.constraint.packed_arrays",),
    "learned_constraints.constraint.mlp_evaluation": (
        "learned_constraints.constraint.packed_views", "learned_constraints.constraint.packed_arrays",
    ),
    "learned_constraints.compiled_kinematics": ("learned_constraints.kinematic_features",),
    "problems._kernels": ("problems.robot_manifolds",),
    "learned_constraints.constraint.compiled_vae": (
        "learned_constraints.constraint.packed_views", "learned_constraints.constraint.packed_arrays",
    ),
}  # fmt: skip
"""For each module of this project's jitted kernel code, the other modules whose source its compiled
code depends on: the jitted functions it calls and the constants it reads (numba freezes both in).
A kernel module's name holds the digests of all of them; ``tests/learned_constraints/test_compiled_mlp.py``
checks the table against the jitted functions each module calls."""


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
    """The arrays :func:`~.mlp_evaluation.mlp_layers_evaluate` reads, three slots per layer: W (out, in), its
    transpose (the forward pass reads a column of W as a row of W^T) and b (out,).

    Raises:
        InvalidData, DimensionMismatch: See :func:`check_mlp_layers`.
    """
    return [array for weight, bias in check_mlp_layers(layers) for array in (weight, weight.T.copy(), bias)]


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


@numba.njit(cache=CACHE)
def within_bounds(x, lower, upper):
    for i in range(x.shape[0]):
        if not lower[i] <= x[i] <= upper[i]:
            return 0
    return 1


@numba.njit(cache=CACHE)
def pull_toward_nearest_sample(x, samples, reach, out):
    nearest, best = 0, np.inf
    for row in range(samples.shape[0]):
        squared = 0.0
        for column in range(samples.shape[1]):
            offset = x[column] - samples[row, column]
            squared += offset * offset
        if squared < best:
            nearest, best = row, squared
    shrink = min(1.0, reach / max(np.sqrt(best), np.finfo(np.float64).tiny))
    for column in range(samples.shape[1]):
        out[column] = samples[nearest, column] + shrink * (x[column] - samples[nearest, column])
    return nearest
"""
"""The callbacks around a one-point ``evaluate(x, h_out, J_out, floats, ints)`` (with ``load``,
which evaluates unless x is the cached point; the Newton projection is
:func:`~learned_constraints.newton.point.project_point`), and the per-state checks of a learned
constraint's projection (``within_bounds``, ``pull_toward_nearest_sample``), written once and
compiled in each generated kernel module (:func:`_kernel_module_source`), which defines ``evaluate``."""

_KERNEL_CONSTANTS = {
    "CACHE": True, "MAX_HALVINGS": MAX_HALVINGS, "RIDGE": RIDGE, "OK": OK, "NOT_CONVERGED": NOT_CONVERGED,
    "NONFINITE_INPUT": NONFINITE_INPUT, "NONFINITE_OUTPUT": NONFINITE_OUTPUT, "WRONG_SHAPE": WRONG_SHAPE,
}  # fmt: skip
"""The constants a kernel module defines for :data:`_KERNELS_SOURCE`, written into its source."""

_STATE_IN = 'Array(float64, 1, "A", readonly=True)'
_CACHE_BUFFERS = 'Array(float64, 1, "C"), Array(float64, 1, "C"), Array(float64, 2, "C")'
_PACKED = 'Array(float64, 1, "C", readonly=True), Array(int64, 1, "C", readonly=True)'
KERNEL_SIGNATURES = {
    "function": f'int64({_STATE_IN}, Array(float64, 1, "A"), {_CACHE_BUFFERS}, {_PACKED})',
    "jacobian": f'int64({_STATE_IN}, Array(float64, 2, "A"), {_CACHE_BUFFERS}, {_PACKED})',
    "project": f'int64(Array(float64, 1, "A"), float64, int64, {_CACHE_BUFFERS}, {_PACKED})',
    "evaluate_many": (
        f'int64(Array(float64, 2, "C", readonly=True), Array(float64, 2, "C"), Array(float64, 3, "C"), {_PACKED})'
    ),
    "within_bounds": f"int64({_STATE_IN}, {_STATE_IN}, {_STATE_IN})",
    "pull_toward_nearest_sample": (
        f'int64({_STATE_IN}, Array(float64, 2, "C", readonly=True), float64, Array(float64, 1, "A"))'
    ),
}
"""The one numba signature each kernel of :class:`ConstraintKernels` is compiled for: a state (or an
output) may be any float64 view OMPL or numpy hands over; the cache buffers and packed arrays are
C-contiguous."""

KERNEL_CACHE_VARIABLE = "LEARNED_CONSTRAINTS_CACHE"
"""Environment variable naming the folder of compiled kernels (default: ``~/.cache/learned-constraints``)."""


def kernel_cache_folder() -> Path:
    """Where generated kernel modules and their compiled code are kept (``$LEARNED_CONSTRAINTS_CACHE``)."""
    configured = os.environ.get(KERNEL_CACHE_VARIABLE)
    return Path(configured) if configured else Path.home() / ".cache" / "learned-constraints"


def _source_digest(module_name: str) -> str:
    """SHA-256 of a module's source file, found without importing the module."""
    module = sys.modules.get(module_name)
    path = inspect.getsourcefile(module) if module is not None else importlib.util.find_spec(module_name).origin
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _global_names(code: CodeType) -> set[str]:
    """The global (and attribute) names a function's code uses, its nested code's included."""
    names = set(code.co_names)
    for constant in code.co_consts:
        if isinstance(constant, CodeType):
            names |= _global_names(constant)
    return names


def jitted_source_digests(functions: Iterable) -> dict[str, str]:
    """SHA-256 of the source of every module whose jitted code ``functions`` run, by module name.

    Follows the jitted functions that each function calls by a global name, transitively. numba's
    cache of a function notices changes to the function's own file only, not to the code it inlines
    or links from other files; a kernel whose cache key holds these digests does.

    Args:
        functions: numba-jitted functions.

    Returns:
        ``{module name: hex digest}``, sorted by module name.
    """
    from numba.core.dispatcher import Dispatcher  # the functions are jitted: numba is imported already

    digests: dict[str, str] = {}
    pending, seen = list(functions), set()
    while pending:
        function = pending.pop().py_func
        if function in seen:
            continue
        seen.add(function)
        digests.setdefault(function.__module__, _source_digest(function.__module__))
        called = (function.__globals__.get(name) for name in _global_names(function.__code__))
        pending += [value for value in called if isinstance(value, Dispatcher)]
    return dict(sorted(digests.items()))


def _code_digests(callees: Sequence[JittedFunction]) -> dict[str, str]:
    """The digests of the source of the callees' modules and of what they depend on
    (:data:`JITTED_CODE_DEPENDENCIES`), by module name; a module outside the table (a model's own
    ``evaluate``) by :func:`jitted_source_digests`."""
    digests: dict[str, str] = {}
    for callee in callees:
        if callee.module in JITTED_CODE_DEPENDENCIES:
            for module in (callee.module, *JITTED_CODE_DEPENDENCIES[callee.module]):
                digests.setdefault(module, _source_digest(module))
        else:
            digests |= jitted_source_digests([getattr(sys.modules[callee.module], callee.name)])
    return dict(sorted(digests.items()))


def _module_header(callees: Sequence[JittedFunction]) -> list[str]:
    """The first lines of a generated kernel module: its imports, and the digests of the code it calls.

    The module imports the jitted functions it calls from other modules and holds the digests of
    their source (:func:`_code_digests`), so that a change to that code gives a new module (and a
    new compile) instead of a stale cached kernel.
    """
    callees = [PROJECT_POINT, *callees]
    return [
        '"""Generated by learned_constraints.constraint.compiled_mlp: one kind of OMPL kernels. Safe to delete."""',
        "import numba",
        "import numpy as np",
        "",
        *(f"from {callee.module} import {callee.name}" for callee in callees),
        "# numba's cache of this module does not notice changes to the code it calls; these digests do.",
        *(f"# {module}: {digest}" for module, digest in _code_digests(callees).items()),
        "",
        *(f"{name} = {value!r}" for name, value in _KERNEL_CONSTANTS.items()),
    ]


def _top_level(function, what: str) -> JittedFunction:
    """``function``, a jitted function, by its module and name; both must lead back to it, since a
    generated module imports it from there."""
    from numba.core.dispatcher import Dispatcher  # a jitted function was given: numba is imported already

    if not isinstance(function, Dispatcher):
        raise InvalidOption(f"The {what} must be a numba-jitted function (numba.njit), got {function!r}.")
    module, name = function.py_func.__module__, function.py_func.__name__
    if getattr(sys.modules.get(module), name, None) is not function:
        raise InvalidOption(
            f"The {what} {module}.{name} is not defined at the top level of an importable module: the "
            "compiled kernels import it from there. Define it at module level (not in a function or __main__)."
        )
    return JittedFunction(module, name)


_VIEW_CALLS = {
    ("f", 1): "float_vector(floats, ints, {slot})",
    ("f", 2): "float_matrix(floats, ints, {slot})",
    ("f", 3): "float_cube(floats, ints, {slot})",
    ("i", 1): "int_vector(ints, {slot})",
    ("i", 2): "int_matrix(ints, {slot})",
}
"""How generated code reads a slot, by dtype kind and dimensions (:mod:`.packed_views`)."""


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


def _kernel_module_source(evaluate_lines: list[str], callees: Sequence[JittedFunction]) -> str:
    """A self-contained module: the imports of ``callees``, ``evaluate`` and :data:`_KERNELS_SOURCE`."""
    return "\n".join(_module_header(callees) + ["", ""] + evaluate_lines) + "\n" + _KERNELS_SOURCE


_loaded_kernels: dict[str, ConstraintKernels] = {}
"""The kernels of this process, by the source of their module."""


def _kernels_of_source(source: str) -> ConstraintKernels:
    """The kernels of a generated kernel module, built or imported once per process."""
    if source not in _loaded_kernels:
        _loaded_kernels[source] = _cached_kernels(source)
    return _loaded_kernels[source]


def _jitted_kernels(namespace: dict, cache: bool) -> ConstraintKernels:
    """The kernels of a generated module's namespace compiled by numba just in time, each for its one
    signature (:data:`KERNEL_SIGNATURES`), with numba's disk cache or without."""
    import numba

    jitted = {name: numba.njit([signature], cache=cache)(namespace[name].py_func) for name, signature in _SIGNATURES}
    return ConstraintKernels(**jitted)


_SIGNATURES = KERNEL_SIGNATURES.items()


def _cached_kernels(source: str) -> ConstraintKernels:
    """The kernels of a generated kernel module in the cache folder, from its extension module
    (:mod:`.ahead_of_time`), writing the module and building the extension first where missing.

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
        extension_name = f"{name}_aot"
        extension = _built_extension(extension_name, folder)
        if extension is not None:
            return _extension_kernels(extension)
        try:
            if not path.is_file() or path.read_text() != source:
                with atomic_write(path, "w") as handle:
                    handle.write(source)
        except OSError:
            return _kernels_in_memory(source)
        module = _imported(name, path)  # cheap: its functions are compiled on first call only
        exports = {kernel: (getattr(module, kernel).py_func, signature) for kernel, signature in _SIGNATURES}
        try:
            build_extension(extension_name, folder, module, exports)
        except Exception as error:  # noqa: BLE001 - numba, distutils and the C compiler raise many kinds
            warnings.warn(
                f"Could not compile the constraint kernels ahead of time ({type(error).__name__}: {error}); "
                "they run through numba's dispatcher instead, the same code, but every process then spends "
                "about a second starting numba. Install a C compiler (e.g. gcc) to build them.",
                RuntimeWarning,
                stacklevel=2,
            )
            return _jitted_kernels(vars(module), cache=True)
        return _extension_kernels(import_extension(extension_name, extension_path(folder, extension_name)))
    finally:
        lock.release()


def _built_extension(name: str, folder: Path):
    """The extension module ``name`` in ``folder``, imported, or ``None`` where it is missing or
    cannot be imported (a truncated or foreign file, built again)."""
    path = extension_path(folder, name)
    if not path.is_file():
        return None
    try:
        return import_extension(name, path)
    except ImportError:
        return None


def _extension_kernels(extension) -> ConstraintKernels:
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


def _kernels_in_memory(source: str) -> ConstraintKernels:
    """The kernels of a generated module compiled in this process only (nothing cached)."""
    namespace: dict = {}
    exec(compile(source.replace("cache=True", "cache=False").replace("CACHE = True", "CACHE = False"),
                 "<constraint kernels>", "exec"), namespace)  # fmt: skip
    return _jitted_kernels(namespace, cache=False)


def mlp_kernels(layers: Layers, features=None) -> tuple[PackedModel, ConstraintKernels]:
    """The packed model and the kernels of a tanh MLP.

    The kernels are those of every tanh MLP (of every robot's features, with ``features``):
    compiled on a machine's first use, then imported from :func:`kernel_cache_folder`; the weights
    are the packed model's ``floats`` and ``ints``.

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
    kernels = _kernels_of_source(_mlp_module_source(features))
    arrays = network if features is None else [*features.chain_arrays().values(), *network]
    ambient_dim = n_inputs if features is None else features.ambient_dim
    return PackedModel(ambient_dim, codim, *pack_arrays(arrays)), kernels


def _mlp_module_source(features=None) -> str:
    """The kernel module of every tanh MLP of x, or with ``features`` of every MLP of phi(q)."""
    if features is None:
        return _kernel_module_source([f"evaluate = {MLP_EVALUATE.name}"], [MLP_EVALUATE])
    first_slot = len(features.chain_arrays())
    outer_call = f"{MLP_LAYERS_EVALUATE.name}(phi, h_out, outer_jacobian, floats, ints, {first_slot})"
    return _feature_module_source(features, outer_call, MLP_LAYERS_EVALUATE)


def feature_function_kernels(
    function: JittedFunction, parameters: np.ndarray, features, codim: int
) -> tuple[PackedModel, ConstraintKernels]:
    """The packed model and the kernels of h(q) = function(phi(q), parameters), a constraint known
    in closed form on kinematic features (e.g. an end effector on a plane): the same one-callback
    kernels as a learned network's, compiled once per ``function`` (see :func:`mlp_kernels`).

    Args:
        function: A numba function defined at the top level of a module, by name, called as
            ``function(phi (n,), parameters (p,), h_out (l,), dh_dphi_out (l, n))``; it writes h and
            dh/dphi in place. Its module is imported only to compile the kernels, and should be
            listed in :data:`JITTED_CODE_DEPENDENCIES` (or it is imported to find its digests).
        parameters: Its constants, shape (p,).
        features: The :class:`~learned_constraints.kinematic_features.KinematicFeatures` phi.
        codim: l, the number of constraints.
    """
    parameters = np.ascontiguousarray(parameters, dtype=np.float64).reshape(-1)
    slot = len(features.chain_arrays())
    outer_call = f"{function.name}(phi, float_vector(floats, ints, {slot}), h_out, outer_jacobian)"
    if function.module not in JITTED_CODE_DEPENDENCIES:
        importlib.import_module(function.module)
    kernels = _kernels_of_source(_feature_module_source(features, outer_call, function))
    packed = pack_arrays([*features.chain_arrays().values(), parameters])
    return PackedModel(features.ambient_dim, int(codim), *packed), kernels


def _feature_module_source(features, outer_call: str, outer: JittedFunction) -> str:
    """The kernel module of ``outer_call`` (which calls ``outer`` on the slots after the chains) of phi(q)."""
    return _kernel_module_source(_feature_evaluate_source(features, outer_call), [EVALUATE_POINT, outer, *_VIEWS])


def evaluator_kernels(evaluator: CompiledEvaluator) -> ConstraintKernels:
    """The kernels around a model's own ``evaluate`` (e.g. the VAE's), compiled once per function.

    Raises:
        InvalidOption: ``evaluator.evaluate`` is not a jitted function at the top level of a module.
    """
    evaluate = _top_level(evaluator.evaluate, "evaluate function")
    return _kernels_of_source(_kernel_module_source([f"evaluate = {evaluate.name}"], [evaluate]))
