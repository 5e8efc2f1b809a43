"""Numba-compiled constraint callbacks: a tanh MLP's value and Jacobian at one point, and Newton.

OMPL calls a constraint about 10^5 times per solve, one point at a time, so the cost of a call is
what matters (``benchmarks/constraint_speed.py`` measures it). This module turns the layers of a tanh MLP
(tanh on the hidden layers, linear output) into a jitted ``evaluate(x, h_out, J_out)`` computing
h (l,) and J (l, d) in one pass (forward, then reverse mode over the l outputs), and wraps any
such evaluator into the kernels a :class:`~learned_constraints.constraint.learned_constraint.LearnedConstraint` calls:
``function`` and ``jacobian`` with a one-point cache (OMPL's Newton always asks for J at the x of
the preceding ``function`` call), ``project``, the whole Newton projection in one call (the
project's one rule, :func:`learned_constraints.newton.point.project_point`), and ``evaluate_many``
for batches. A constraint known in closed form on a robot's site poses
is compiled the same way (:func:`feature_function_kernels`).

Each network gets its own generated source: one loop nest per layer with the layer sizes as
literals and the weights as frozen constant arrays, each accumulating into a vector along
contiguous rows (which vectorises); tanh is written as
``1 - 2 / (exp(2 z) + 1)`` (cheaper than ``np.tanh`` in numba, the same value to float64 rounding).
Kernels are compiled once per network and reused (keyed by a hash of the weights). Across
processes, the network's source (weights included, as exact bytes, and the digests of the code it
calls, :func:`jitted_source_digests`) is written as a module to :func:`kernel_cache_folder` and
compiled there with numba's ``cache=True``, so the next process loads the machine code instead of
compiling again (see ``tests/learned_constraints/test_compiled_mlp.py``). The numba cache is this
machine's own; a checkpoint never carries code.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import CodeType

import numba
import numpy as np
from numba import types
from numba.core.dispatcher import Dispatcher

from ..atomic_files import atomic_write
from ..exceptions import DimensionMismatch, InvalidData
from ..newton.point import project_point
from ..newton.rule import MAX_HALVINGS, RIDGE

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

_MAX_CACHED_KERNELS = 16

Layers = Sequence[tuple[np.ndarray, np.ndarray]]
"""A tanh MLP as ``[(W_1 (n_1, d), b_1 (n_1,)), ..., (W_L (l, n_{L-1}), b_L (l,))]``."""


@dataclass(frozen=True)
class CompiledEvaluator:
    """A jitted constraint evaluator for one point.

    Attributes:
        ambient_dim: d, the ambient dimension.
        codim: l, the number of constraints.
        evaluate: numba function ``evaluate(x (d,), h_out (l,), J_out (l, d))`` writing h(x) and
            dh/dx in place (C-contiguous float64 buffers).
    """

    ambient_dim: int
    codim: int
    evaluate: Callable


@dataclass(frozen=True)
class ConstraintKernels:
    """The jitted callbacks of a compiled constraint; each returns a status code (``OK``, ...).

    ``cache_x`` (d,), ``cache_h`` (l,) and ``cache_J`` (l, d) are the caller's C-contiguous
    buffers holding the last point evaluated; fill ``cache_x`` with NaN to start empty.

    Attributes:
        function: ``function(x (d,), out (l,), cache_x, cache_h, cache_J) -> status``.
        jacobian: ``jacobian(x (d,), out (l, d), cache_x, cache_h, cache_J) -> status``.
        project: ``project(x (d,), tolerance, max_iterations, cache_x, cache_h, cache_J) -> status``,
            the Newton projection of :mod:`learned_constraints.newton.rule` (at most
            ``max_iterations`` minimum-norm steps while ||h|| > tolerance, each halved up to
            ``MAX_HALVINGS`` times while it does not reduce ||h||; OK iff ||h|| <= tolerance),
            modifying ``x`` in place, by :func:`~learned_constraints.newton.point.project_point`.
        evaluate_many: ``evaluate_many(X (N, d), H_out (N, l), J_out (N, l, d)) -> row``: h and J
            at every row of X (C-contiguous float64), NaN rows where X has NaN or inf; returns -1,
            or the first row where the constraint itself gave NaN or inf (later rows unset).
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


def _mlp_source(layers: list[tuple[np.ndarray, np.ndarray]]) -> str:
    """Source of ``evaluate(x, h_out, J_out)`` for these layer sizes; the weights are globals W0, b0,
    ... and their transposes WT0, ... (the forward pass reads a column of W as a row of WT).

    Every loop nest runs its innermost loop along a contiguous row, accumulating into a vector
    (``z[i] += WT[j, i] * x[j]``) rather than into one sum: independent accumulators that the
    compiler vectorises, where a single running sum is one chain of dependent additions."""
    n_layers = len(layers)
    codim = layers[-1][0].shape[0]
    lines = ["def evaluate(x, h_out, J_out):"]
    previous = "x"
    for k, (weight, _) in enumerate(layers):
        n_out, n_in = weight.shape
        last = k == n_layers - 1
        target = "h_out" if last else f"a{k}"
        if not last:
            lines.append(f"    a{k} = np.empty({n_out})")
        lines += [
            f"    for i in range({n_out}):",
            f"        {target}[i] = b{k}[i]",
            f"    for j in range({n_in}):",
            f"        v = {previous}[j]",
            f"        for i in range({n_out}):",
            f"            {target}[i] += WT{k}[j, i] * v",
        ]
        if not last:
            lines += [f"    for i in range({n_out}):", f"        a{k}[i] = 1.0 - 2.0 / (np.exp(2.0 * a{k}[i]) + 1.0)"]
        previous = target
    # Reverse mode for all l outputs at once: G = dh/d(input of layer k), shape (l, n_in).
    lines += [f"    G = np.zeros(({codim}, {codim}))", f"    for r in range({codim}):", "        G[r, r] = 1.0"]
    for k in range(n_layers - 1, -1, -1):
        n_out, n_in = layers[k][0].shape
        target = "J_out" if k == 0 else "H"
        if k > 0:
            lines.append(f"    H = np.empty(({codim}, {n_in}))")
        lines += [
            f"    for r in range({codim}):",
            f"        for j in range({n_in}):",
            f"            {target}[r, j] = 0.0",
            f"        for i in range({n_out}):",
            "            g = G[r, i]",
            f"            for j in range({n_in}):",
            f"                {target}[r, j] += g * W{k}[i, j]",
        ]
        if k > 0:
            lines += [
                f"        for j in range({n_in}):",
                f"            a = a{k - 1}[j]",
                "            H[r, j] *= 1.0 - a * a",
                "    G = H",
            ]
    return "\n".join(lines) + "\n"


MLP_FASTMATH = {"contract"}
"""numba's ``fastmath`` flags of the MLP's ``evaluate``: multiplies and adds may fuse (FMA), nothing
else (no reassociation, NaN and inf kept), so h and J agree with the plain loops to float64
rounding."""


_KERNELS_SOURCE = """
state_in = types.Array(types.float64, 1, "A", readonly=True)
state_inout = types.Array(types.float64, 1, "A")
out_1d = types.Array(types.float64, 1, "A")
out_2d = types.Array(types.float64, 2, "A")
cache_1d = types.Array(types.float64, 1, "C")
cache_2d = types.Array(types.float64, 2, "C")
points_in = types.Array(types.float64, 2, "C", readonly=True)
points_out_3d = types.Array(types.float64, 3, "C")


@numba.njit(cache=CACHE)
def load(x, cache_x, cache_h, cache_J):
    same = True
    for i in range(D):
        if x[i] != cache_x[i]:  # NaN in the cache (empty) never compares equal
            same = False
            break
    if same:
        return OK
    for i in range(D):
        value = x[i]
        if not np.isfinite(value):
            cache_x[0] = np.nan
            return NONFINITE_INPUT
        cache_x[i] = value
    evaluate(cache_x, cache_h, cache_J)
    for r in range(L):
        if not np.isfinite(cache_h[r]):
            cache_x[0] = np.nan
            return NONFINITE_OUTPUT
    return OK


@numba.njit([types.int64(state_in, out_1d, cache_1d, cache_1d, cache_2d)], cache=CACHE)
def function(x, out, cache_x, cache_h, cache_J):
    if x.shape[0] != D or out.shape[0] != L:
        return WRONG_SHAPE
    status = load(x, cache_x, cache_h, cache_J)
    if status != OK:
        return status
    for r in range(L):
        out[r] = cache_h[r]
    return OK


@numba.njit([types.int64(state_in, out_2d, cache_1d, cache_1d, cache_2d)], cache=CACHE)
def jacobian(x, out, cache_x, cache_h, cache_J):
    if x.shape[0] != D or out.shape[0] != L or out.shape[1] != D:
        return WRONG_SHAPE
    status = load(x, cache_x, cache_h, cache_J)
    if status != OK:
        return status
    for r in range(L):
        for j in range(D):
            out[r, j] = cache_J[r, j]
    return OK


@numba.njit([types.int64(state_inout, types.float64, types.int64, cache_1d, cache_1d, cache_2d)], cache=CACHE)
def project(x, tolerance, max_iterations, cache_x, cache_h, cache_J):
    if x.shape[0] != D:
        return WRONG_SHAPE
    status = load(x, cache_x, cache_h, cache_J)
    if status != OK:
        return status
    converged = project_point(evaluate, cache_x, cache_h, cache_J, tolerance, max_iterations, MAX_HALVINGS, RIDGE)
    for j in range(D):
        x[j] = cache_x[j]
    return OK if converged else NOT_CONVERGED


@numba.njit([types.int64(points_in, cache_2d, points_out_3d)], cache=CACHE)
def evaluate_many(X, H, J):
    x = np.empty(D)
    for n in range(X.shape[0]):
        finite = True
        for i in range(D):
            x[i] = X[n, i]
            finite = finite and np.isfinite(x[i])
        if not finite:
            for r in range(L):
                H[n, r] = np.nan
                for i in range(D):
                    J[n, r, i] = np.nan
            continue
        evaluate(x, H[n], J[n])
        for r in range(L):
            if not np.isfinite(H[n, r]):
                return n
    return -1
"""
"""The callbacks around a one-point ``evaluate(x, h_out, J_out)`` (with ``load``, which
evaluates unless x is the cached point; the Newton projection is
:func:`~learned_constraints.newton.point.project_point`). Written once as source and compiled in a
namespace that supplies ``evaluate``, ``project_point``, ``MAX_HALVINGS``, ``RIDGE``, ``D``, ``L``
and ``CACHE``, either in memory or from a generated module on disk (see :func:`mlp_kernels`)."""


def _kernel_globals(ambient_dim: int, codim: int, cache: bool) -> dict:
    """What :data:`_KERNELS_SOURCE` needs besides ``evaluate``."""
    return {
        "np": np, "numba": numba, "types": types, "project_point": project_point,
        "D": int(ambient_dim), "L": int(codim), "CACHE": cache, "MAX_HALVINGS": MAX_HALVINGS, "RIDGE": RIDGE,
        "OK": OK, "NOT_CONVERGED": NOT_CONVERGED,
        "NONFINITE_INPUT": NONFINITE_INPUT, "NONFINITE_OUTPUT": NONFINITE_OUTPUT, "WRONG_SHAPE": WRONG_SHAPE,
    }  # fmt: skip


def compile_constraint_kernels(evaluator: CompiledEvaluator) -> ConstraintKernels:
    """Build the jitted ``function``/``jacobian``/``project`` callbacks around an evaluator, in memory.

    Compiles eagerly (seconds, mostly numba's per-function pipeline, not the network's size), so
    no compilation happens during a solve; nothing is cached across processes.

    Args:
        evaluator: The constraint at one point.

    Returns:
        The kernels (see :class:`ConstraintKernels`).
    """
    namespace = _kernel_globals(evaluator.ambient_dim, evaluator.codim, cache=False)
    namespace["evaluate"] = evaluator.evaluate
    exec(compile(_KERNELS_SOURCE, "<constraint kernels>", "exec"), namespace)
    return _kernels_of(namespace)


def _kernels_of(namespace: dict) -> ConstraintKernels:
    """The kernels that :data:`_KERNELS_SOURCE` defined in ``namespace``."""
    return ConstraintKernels(**{name: namespace[name] for name in ConstraintKernels.__dataclass_fields__})


KERNEL_CACHE_VARIABLE = "LEARNED_CONSTRAINTS_CACHE"
"""Environment variable naming the folder of compiled networks (default: ``~/.cache/learned-constraints``)."""

_kernel_cache: OrderedDict[object, tuple[CompiledEvaluator, ConstraintKernels]] = OrderedDict()


def _remember(
    key: object, build: Callable[[], tuple[CompiledEvaluator, ConstraintKernels]]
) -> tuple[CompiledEvaluator, ConstraintKernels]:
    if key in _kernel_cache:
        _kernel_cache.move_to_end(key)
        return _kernel_cache[key]
    entry = build()
    _kernel_cache[key] = entry
    while len(_kernel_cache) > _MAX_CACHED_KERNELS:
        _kernel_cache.popitem(last=False)
    return entry


def kernel_cache_folder() -> Path:
    """Where generated kernel modules and numba's compiled code are kept (``$LEARNED_CONSTRAINTS_CACHE``)."""
    configured = os.environ.get(KERNEL_CACHE_VARIABLE)
    return Path(configured) if configured else Path.home() / ".cache" / "learned-constraints"


def _hex_array(name: str, array: np.ndarray) -> str:
    """A module line defining ``name`` as ``array`` exactly (its bytes in hex)."""
    dtype = array.dtype.newbyteorder("<").str
    data = np.ascontiguousarray(array, dtype=dtype).tobytes().hex()
    return f'{name} = np.frombuffer(bytes.fromhex("{data}"), dtype="{dtype}").reshape({array.shape}).copy()'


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
    return [
        '"""Generated by learned_constraints.constraint.compiled_mlp: one set of OMPL kernels. Safe to delete."""',
        "import numba",
        "import numpy as np",
        "from numba import types",
        "",
        *(f"from {callee.py_func.__module__} import {callee.py_func.__name__}" for callee in callees),
        "# numba's cache of this module does not notice changes to the code it calls; these digests do.",
        *(f"# {module}: {digest}" for module, digest in jitted_source_digests(callees).items()),
        "",
    ]


def _constant_lines(ambient_dim: int, codim: int) -> list[str]:
    constants = _kernel_globals(ambient_dim, codim, cache=True)
    return [f"{name} = {value!r}" for name, value in constants.items() if isinstance(value, (int, float, bool))]


def _feature_lines(features, outer_call: str) -> list[str]:
    """The kinematic chains, and ``evaluate`` = ``outer_call`` (h and dh/dphi at phi) chained with dphi/dq."""
    chain = features.chain_arrays()
    lines = [_hex_array(name.upper(), array) for name, array in chain.items()]
    lines += [f"N_FEATURES = {features.n_features}", "", "", "@numba.njit(cache=True)"]
    source = _FEATURE_EVALUATE_SOURCE.replace("CHAIN", ", ".join(name.upper() for name in chain))
    return lines + [source.replace("OUTER_CALL", outer_call)]


def _mlp_module_source(layers: list[tuple[np.ndarray, np.ndarray]], features=None) -> str:
    """A self-contained module: the weights (as exact hex bytes), ``evaluate`` and the kernels.

    With ``features`` (:class:`~learned_constraints.kinematic_features.KinematicFeatures`), the MLP
    reads phi(q): the module also holds the kinematic chains, and ``evaluate`` chains the features'
    Jacobian into the MLP's (see :func:`_module_header` for what it imports).
    """
    callees = [project_point]
    if features is not None:
        from ..kinematic_features import evaluate_point  # features given: the module is loaded already

        callees.append(evaluate_point)
    ambient_dim = layers[0][0].shape[1] if features is None else features.ambient_dim
    lines = _module_header(callees) + _constant_lines(ambient_dim, layers[-1][0].shape[0])
    for k, (weight, bias) in enumerate(layers):
        lines += [_hex_array(f"W{k}", weight), _hex_array(f"WT{k}", weight.T), _hex_array(f"b{k}", bias)]
    flags = ", ".join(repr(flag) for flag in sorted(MLP_FASTMATH))
    decorator = f"@numba.njit(cache=True, fastmath={{{flags}}})"
    if features is None:
        lines += ["", "", decorator, _mlp_source(layers)]
        return "\n".join(lines) + _KERNELS_SOURCE
    lines += ["", "", decorator, _mlp_source(layers).replace("def evaluate(", "def mlp_evaluate(", 1)]
    lines += _feature_lines(features, "mlp_evaluate(phi, h_out, outer_jacobian)")
    return "\n".join(lines) + _KERNELS_SOURCE


def _feature_function_module_source(function: Dispatcher, parameters: np.ndarray, features, codim: int) -> str:
    """A self-contained module: h(q) = function(phi(q), PARAMETERS), ``evaluate`` and the kernels."""
    from ..kinematic_features import evaluate_point  # features given: the module is loaded already

    lines = _module_header([project_point, evaluate_point, function])
    lines += _constant_lines(features.ambient_dim, codim) + [_hex_array("PARAMETERS", parameters)]
    lines += _feature_lines(features, f"{function.py_func.__name__}(phi, PARAMETERS, h_out, outer_jacobian)")
    return "\n".join(lines) + _KERNELS_SOURCE


_FEATURE_EVALUATE_SOURCE = """def evaluate(x, h_out, J_out):
    phi = np.empty(N_FEATURES)
    phi_jacobian = np.empty((N_FEATURES, D))
    outer_jacobian = np.empty((L, N_FEATURES))
    evaluate_point(x, phi, phi_jacobian, CHAIN)
    OUTER_CALL
    for r in range(L):
        for j in range(D):
            s = 0.0
            for k in range(N_FEATURES):
                s += outer_jacobian[r, k] * phi_jacobian[k, j]
            J_out[r, j] = s
"""
"""``evaluate`` of a function of kinematic features: phi and dphi/dq, h and dh/dphi at phi
(``OUTER_CALL``, e.g. the MLP), then J = dh/dphi dphi/dq."""


def _cached_kernels(source: str) -> tuple[CompiledEvaluator, ConstraintKernels]:
    """Import a generated kernel module from the cache folder, writing it first if missing.

    numba caches the compiled code beside the module, so only the first process that meets a
    constraint compiles it. Where the folder cannot be written, compiles in memory instead.
    """
    name = "lc_mlp_" + hashlib.sha256(source.encode()).hexdigest()[:32]
    folder = kernel_cache_folder()
    path = folder / f"{name}.py"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text() != source:
            with atomic_write(path, "w") as handle:
                handle.write(source)
    except OSError:
        return _module_in_memory(source)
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
    evaluator = CompiledEvaluator(ambient_dim=module.D, codim=module.L, evaluate=module.evaluate)
    return evaluator, _kernels_of(vars(module))


def _module_in_memory(source: str) -> tuple[CompiledEvaluator, ConstraintKernels]:
    """The generated module's kernels compiled in memory (where the cache folder cannot be written)."""
    namespace: dict = {}
    exec(compile(source.replace("cache=True", "cache=False").replace("CACHE = True", "CACHE = False"),
                 "<compiled tanh MLP>", "exec"), namespace)  # fmt: skip
    evaluator = CompiledEvaluator(ambient_dim=namespace["D"], codim=namespace["L"], evaluate=namespace["evaluate"])
    return evaluator, _kernels_of(namespace)


def mlp_kernels(layers: Layers, features=None) -> tuple[CompiledEvaluator, ConstraintKernels]:
    """Compiled evaluator and kernels of a tanh MLP, reused for identical weights.

    Within a process the kernels of identical weights are shared; across processes numba's cache
    in :func:`kernel_cache_folder` spares the compilation (seconds) after the first time.

    Args:
        layers: The MLP (see :data:`Layers`).
        features: ``None`` (the MLP reads x), or the
            :class:`~learned_constraints.kinematic_features.KinematicFeatures` phi it reads: h(x) = MLP(phi(x)).

    Raises:
        InvalidData, DimensionMismatch: See :func:`check_mlp_layers`; with features, an MLP that
            does not take their n inputs.
    """
    layers = check_mlp_layers(layers)
    digest = hashlib.sha256()
    for weight, bias in layers:
        digest.update(np.asarray(weight.shape, dtype=np.int64).tobytes())
        digest.update(weight.tobytes())
        digest.update(bias.tobytes())
    if features is not None:
        if layers[0][0].shape[1] != features.n_features:
            raise DimensionMismatch(
                f"The MLP takes {layers[0][0].shape[1]} inputs, but there are {features.n_features} features."
            )
        for array in features.chain_arrays().values():
            digest.update(array.tobytes())
    return _remember(("mlp", digest.hexdigest()), lambda: _cached_kernels(_mlp_module_source(layers, features)))


def evaluator_kernels(evaluate: Callable, ambient_dim: int, codim: int) -> tuple[CompiledEvaluator, ConstraintKernels]:
    """Kernels around a model's own jitted ``evaluate(x, h_out, J_out)``, reused per function."""
    evaluator = CompiledEvaluator(ambient_dim=int(ambient_dim), codim=int(codim), evaluate=evaluate)
    return _remember(("evaluator", id(evaluate)), lambda: (evaluator, compile_constraint_kernels(evaluator)))


def feature_function_kernels(
    function: Dispatcher, parameters: np.ndarray, features, codim: int
) -> tuple[CompiledEvaluator, ConstraintKernels]:
    """Compiled evaluator and kernels of h(q) = function(phi(q), parameters), a constraint known in
    closed form on kinematic features (e.g. an end effector on a plane): the same one-callback
    kernels as a learned network's, cached across processes alike (see :func:`mlp_kernels`).

    Args:
        function: A numba-jitted function defined at the top level of a module, called as
            ``function(phi (n,), parameters (p,), h_out (l,), dh_dphi_out (l, n))``; it writes h and
            dh/dphi in place.
        parameters: Its constants, shape (p,), frozen into the kernels.
        features: The :class:`~learned_constraints.kinematic_features.KinematicFeatures` phi.
        codim: l, the number of constraints.
    """
    parameters = np.ascontiguousarray(parameters, dtype=np.float64).reshape(-1)
    source = _feature_function_module_source(function, parameters, features, int(codim))
    return _remember(("feature function", source), lambda: _cached_kernels(source))
