"""Export a fitted tanh-MLP model as a self-contained C++ ``ompl::base::Constraint`` header.

``export_cpp(model, out_dir)`` writes ``out_dir/<ClassName>.h`` and ``out_dir/README.md``. The
header bakes the network's weights in (printed with ``repr(float)``, so every weight parses back
to the same double) and needs only OMPL (>= 1.4) and Eigen 3, C++14. It evaluates the same
mathematics as the Python fast path (:mod:`learned_constraints.constraint.compiled_mlp`)::

    h(q) = W_n tanh(... tanh(W_1 q + b_1) ...) + b_n                  shape (l,)
    J(q) = W_n D_{n-1} W_{n-1} ... D_1 W_1,  D_k = diag(1 - a_k^2)    shape (l, d)

with a_k the k-th hidden activation, and a ``project`` override that mirrors the project's one
Newton projection, :func:`learned_constraints.newton.point.project_point` (the rule of
:mod:`learned_constraints.newton.rule`, its ridge and halvings baked in), with one network
evaluation per trial point. Any model with ``mlp_layers()``, ``ambient_dim`` and
``codim`` (an ECoMaNN) can be exported; other kinds (the VAE) raise :class:`.InvalidOption`.
"""

from __future__ import annotations

import hashlib
import os
import re
from importlib import metadata
from pathlib import Path

import numpy as np

from ..atomic_files import atomic_write
from ..constraint.compiled_mlp import check_mlp_layers
from ..constraint.fitted_model import TanhMLPModel
from ..exceptions import DimensionMismatch, InvalidOption
from ..newton.rule import MAX_HALVINGS, RIDGE

README_NAME = "README.md"
DEFAULT_CLASS_NAME = "LearnedConstraint"

_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_CPP_KEYWORDS = frozenset(
    "alignas alignof and and_eq asm auto bitand bitor bool break case catch char char8_t char16_t char32_t "
    "class compl concept const consteval constexpr constinit const_cast continue co_await co_return co_yield "
    "decltype default delete do double dynamic_cast else enum explicit export extern false float for friend "
    "goto if inline int long mutable namespace new noexcept not not_eq nullptr operator or or_eq private "
    "protected public register reinterpret_cast requires return short signed sizeof static static_assert "
    "static_cast struct switch template this thread_local throw true try typedef typeid typename union "
    "unsigned using virtual void volatile wchar_t while xor xor_eq".split()
)
_WEIGHTS_PER_LINE = 4


def _model_kind(model) -> str:
    return str(getattr(model, "checkpoint_kind", type(model).__name__))


def check_class_name(class_name: str) -> str:
    """Return ``class_name`` if it is a usable C++ class name.

    Raises:
        InvalidOption: Not an identifier starting with a letter, a C++ keyword, or containing
            ``__`` (reserved in C++).
    """
    if not isinstance(class_name, str) or not _IDENTIFIER.match(class_name) or "__" in class_name:
        raise InvalidOption(
            f"Class name {class_name!r} is not a usable C++ identifier; use letters, digits and single "
            "underscores, starting with a letter (e.g. LearnedSphereConstraint)."
        )
    if class_name in _CPP_KEYWORDS:
        raise InvalidOption(f"Class name {class_name!r} is a C++ keyword; choose another, e.g. LearnedConstraint.")
    return class_name


def default_class_name(model) -> str:
    """``Learned<Dataset>Constraint`` from the training dataset's name when the model records one
    (e.g. ``LearnedSphereConstraint``), else ``LearnedConstraint``."""
    meta = getattr(model, "dataset_meta_", None) or {}
    words = re.findall(r"[A-Za-z0-9]+", str(meta.get("name", "")))
    if not words:
        return DEFAULT_CLASS_NAME
    return "Learned" + "".join(word[:1].upper() + word[1:] for word in words) + "Constraint"


def exportable_layers(model) -> list[tuple[np.ndarray, np.ndarray]]:
    """The model's tanh-MLP layers, checked against its dimensions.

    Returns:
        ``[(W (out, in), b (out,)), ...]``, first layer first, float64.

    Raises:
        InvalidOption: The model is no :class:`~learned_constraints.constraint.fitted_model.TanhMLPModel`
            (e.g. a VAE) or has no dimensions.
        NotFitted: The model is not fitted.
        InvalidData, DimensionMismatch: Broken layers, or layers that disagree with d or l.
    """
    kind = _model_kind(model)
    if not isinstance(model, TanhMLPModel):
        raise InvalidOption(
            f"model kind {kind!r} cannot be exported to C++ yet; only models that are a single tanh MLP "
            "(mlp_layers(), e.g. ECoMaNN) can. Train an ECoMaNN on the same data to get an exportable model."
        )
    try:
        ambient_dim, codim = int(model.ambient_dim), int(model.codim)
    except AttributeError:
        raise InvalidOption(
            f"{type(model).__name__} has no ambient_dim/codim; export a fitted model (lc.load(path) or "
            "lc.ECoMaNN(...).fit(X))."
        ) from None
    layers = check_mlp_layers(model.mlp_layers())
    if (layers[0][0].shape[1], layers[-1][0].shape[0]) != (ambient_dim, codim):
        raise DimensionMismatch(
            f"{type(model).__name__}.mlp_layers() maps d={layers[0][0].shape[1]} to l={layers[-1][0].shape[0]}, "
            f"but the model reports d={ambient_dim}, l={codim}. The model is inconsistent; retrain it."
        )
    return layers


def weights_digest(layers: list[tuple[np.ndarray, np.ndarray]]) -> str:
    """SHA-256 over the layer shapes and float64 bytes (written into the header to identify it)."""
    digest = hashlib.sha256()
    for weight, bias in layers:
        digest.update(np.asarray(weight.shape, dtype=np.int64).tobytes())
        digest.update(np.ascontiguousarray(weight, dtype=np.float64).tobytes())
        digest.update(np.ascontiguousarray(bias, dtype=np.float64).tobytes())
    return digest.hexdigest()


# -- C++ source -----------------------------------------------------------------------------------
def _literals(values: np.ndarray, indent: str) -> str:
    """Doubles as C++ literals that parse back to the same bits, a few per line."""
    texts = [repr(float(value)) for value in np.asarray(values, dtype=np.float64).ravel()]
    rows = [", ".join(texts[i : i + _WEIGHTS_PER_LINE]) for i in range(0, len(texts), _WEIGHTS_PER_LINE)]
    return (",\n" + indent).join(rows)


def _matrix_type(rows: int, cols: int) -> str:
    # Eigen stores a column vector column-major only; every other shape row-major, as numpy does.
    order = "Eigen::ColMajor" if cols == 1 and rows != 1 else "Eigen::RowMajor"
    return f"Eigen::Matrix<double, {rows}, {cols}, {order}>"


def _parameter_accessors(layers: list[tuple[np.ndarray, np.ndarray]]) -> str:
    indent = " " * 12
    parts = []
    for k, (weight, bias) in enumerate(layers):
        n_out, n_in = weight.shape
        parts.append(
            f"""        /** W_{k + 1}, shape ({n_out}, {n_in}). */
        static Eigen::Map<const {_matrix_type(n_out, n_in)}> weight{k}()
        {{
            static const double data[{n_out * n_in}] = {{
            {_literals(weight, indent)}}};
            return Eigen::Map<const {_matrix_type(n_out, n_in)}>(data);
        }}

        /** b_{k + 1}, shape ({n_out},). */
        static Eigen::Map<const Eigen::Matrix<double, {n_out}, 1>> bias{k}()
        {{
            static const double data[{n_out}] = {{
            {_literals(bias, indent)}}};
            return Eigen::Map<const Eigen::Matrix<double, {n_out}, 1>>(data);
        }}
"""
        )
    return "\n".join(parts)


def _forward_body(layers: list[tuple[np.ndarray, np.ndarray]]) -> str:
    lines = []
    previous = "q"
    for k in range(len(layers) - 1):
        affine = f"weight{k}() * {previous} + bias{k}()"
        lines.append(f"            a.a{k} = (1.0 - 2.0 / ((2.0 * ({affine}).array()).exp() + 1.0)).matrix();")
        previous = f"a.a{k}"
    last = len(layers) - 1
    if last == 0:
        lines.append("            static_cast<void>(a);  // no hidden layers")
    lines.append(f"            h = weight{last}() * {previous} + bias{last}();")
    return "\n".join(lines)


def _backward_body(layers: list[tuple[np.ndarray, np.ndarray]]) -> str:
    """J = W_n D_{n-1} W_{n-1} ... D_1 W_1, accumulated from the output side."""
    last = len(layers) - 1
    if last == 0:
        return "            static_cast<void>(a);  // no hidden layers: J = W_1\n            J = weight0();"
    codim = layers[-1][0].shape[0]
    lines = []
    product = f"weight{last}()"
    for k in range(last - 1, -1, -1):
        width = layers[k][0].shape[0]
        lines.append(
            f"            const Eigen::Matrix<double, {codim}, {width}> g{k} =\n"
            f"                (({product}).array().rowwise() * (1.0 - a.a{k}.array().square()).transpose()).matrix();"
        )
        product = f"g{k} * weight{k}()"
    lines.append(f"            J = {product};")
    return "\n".join(lines)


def _activation_members(layers: list[tuple[np.ndarray, np.ndarray]]) -> str:
    if len(layers) == 1:
        return "            char unused;  // a network without hidden layers has no activations"
    return "\n".join(
        f"            Eigen::Matrix<double, {weight.shape[0]}, 1> a{k};  // tanh of layer {k + 1}"
        for k, (weight, _) in enumerate(layers[:-1])
    )


def header_source(layers: list[tuple[np.ndarray, np.ndarray]], class_name: str, description: dict[str, str]) -> str:
    """The C++ header defining ``learned_constraints::<class_name>``.

    Args:
        layers: Checked tanh-MLP layers (see :func:`exportable_layers`).
        class_name: A checked C++ class name.
        description: ``label -> value`` lines for the header's comment (kind, data hash, ...).
    """
    ambient_dim = layers[0][0].shape[1]
    codim = layers[-1][0].shape[0]
    sizes = " -> ".join(str(size) for size in [ambient_dim, *(weight.shape[0] for weight, _ in layers)])
    digest = weights_digest(layers)
    guard = f"LEARNED_CONSTRAINTS_{class_name.upper()}_{digest[:8].upper()}_H"
    about = "\n".join(f"//   {label}: {value}" for label, value in description.items())
    return f"""// {class_name}.h: a learned equality constraint h(q) = 0 as an ompl::base::Constraint.
// Generated by `learned-constraints export`; do not edit (re-export the model instead).
//
{about}
//   ambient dimension d = {ambient_dim}, number of constraints l = {codim}, manifold dimension {ambient_dim - codim}
//   network: tanh MLP {sizes} (input normalisation and output scale folded into the weights)
//   weights SHA-256: {digest}
//
//   h(q) = W_n tanh(... tanh(W_1 q + b_1) ...) + b_n                  shape (l,)
//   J(q) = W_n D_(n-1) W_(n-1) ... D_1 W_1, D_k = diag(1 - a_k^2)     shape (l, d)
//   a_k = tanh(z_k), the activation of hidden layer k, evaluated as 1 - 2 / (exp(2 z_k) + 1) (vectorised
//   exp; exact at +-inf), as learned_constraints' compiled Python path does.
//
// Needs only OMPL (>= 1.4) and Eigen 3; C++14. Header-only: include it in any number of files.
// Fixed-size Eigen types: no heap allocation per call, and no mutable state, so one instance may be
// shared between planning threads.
// A state with NaN or inf gives NaN values, which OMPL treats as unsatisfied (project returns false).

#ifndef {guard}
#define {guard}

#include <limits>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <ompl/base/Constraint.h>
#include <ompl/util/Exception.h>

namespace learned_constraints
{{
    class {class_name} : public ompl::base::Constraint
    {{
    public:
        enum : unsigned int
        {{
            AMBIENT_DIM = {ambient_dim},  // d
            CODIM = {codim},  // l
            MAX_HALVINGS = {MAX_HALVINGS}  // learned_constraints.newton.rule.MAX_HALVINGS
        }};

        /** \\brief tolerance: projection tolerance on ||h|| [units of h, ~ distance to the manifold];
         * maxIterations: Newton iteration limit of project(). */
        explicit {class_name}(double tolerance = ompl::magic::CONSTRAINT_PROJECTION_TOLERANCE,
                    unsigned int maxIterations = ompl::magic::CONSTRAINT_PROJECTION_MAX_ITERATIONS)
          : ompl::base::Constraint(AMBIENT_DIM, CODIM, tolerance)
        {{
            setMaxIterations(maxIterations);
        }}

        using ompl::base::Constraint::function;
        using ompl::base::Constraint::jacobian;
        using ompl::base::Constraint::project;

        /** \\brief h(x). x: shape (d,); out: shape (l,). */
        void function(const Eigen::Ref<const Eigen::VectorXd> &x, Eigen::Ref<Eigen::VectorXd> out) const override
        {{
            checkSize("function", "x", x.size(), AMBIENT_DIM);
            checkSize("function", "out", out.size(), CODIM);
            const Point q = x;
            Activations a;
            Value h;
            forward(q, a, h);
            out = h;
        }}

        /** \\brief dh/dx. x: shape (d,); out: shape (l, d). */
        void jacobian(const Eigen::Ref<const Eigen::VectorXd> &x, Eigen::Ref<Eigen::MatrixXd> out) const override
        {{
            checkSize("jacobian", "x", x.size(), AMBIENT_DIM);
            checkSize("jacobian", "out rows", out.rows(), CODIM);
            checkSize("jacobian", "out cols", out.cols(), AMBIENT_DIM);
            const Point q = x;
            Activations a;
            Value h;
            Jacobian J;
            forward(q, a, h);
            backward(a, J);
            out = J;
        }}

        /** \\brief h(x), shape (l,), and dh/dx, shape (l, d), in one pass. */
        void valueAndJacobian(const Eigen::Ref<const Eigen::VectorXd> &x, Eigen::Ref<Eigen::VectorXd> value,
                              Eigen::Ref<Eigen::MatrixXd> jacobianOut) const
        {{
            checkSize("valueAndJacobian", "x", x.size(), AMBIENT_DIM);
            checkSize("valueAndJacobian", "value", value.size(), CODIM);
            checkSize("valueAndJacobian", "jacobian rows", jacobianOut.rows(), CODIM);
            checkSize("valueAndJacobian", "jacobian cols", jacobianOut.cols(), AMBIENT_DIM);
            const Point q = x;
            Activations a;
            Value h;
            Jacobian J;
            forward(q, a, h);
            backward(a, J);
            value = h;
            jacobianOut = J;
        }}

        /** \\brief Newton onto h = 0, x modified in place; mirrors learned_constraints.newton.point.project_point
         * (the rule of learned_constraints.newton.rule). At most getMaxIterations() minimum-norm steps
         * s = J^T (J J^T + ridge I)^-1 h, ridge = {RIDGE!r} ||J||_F^2, while ||h||^2 > getTolerance()^2;
         * each step is halved (up to MAX_HALVINGS times) until the trial point is finite, h is finite
         * there and ||h|| is smaller, and Newton stops where no halving helps or J = 0.
         * Returns true iff ||h(x)|| <= getTolerance(). */
        bool project(Eigen::Ref<Eigen::VectorXd> x) const override
        {{
            checkSize("project", "x", x.size(), AMBIENT_DIM);
            Point q = x;
            Activations a;
            Value h;
            Jacobian J;
            forward(q, a, h);
            backward(a, J);
            const double squaredTolerance = getTolerance() * getTolerance();
            double norm = h.squaredNorm();
            unsigned int iteration = 0;
            while (norm > squaredTolerance && iteration < getMaxIterations())
            {{
                ++iteration;
                Gram gram = J * J.transpose();
                const double trace = gram.trace();  // ||J||_F^2
                if (!(trace > std::numeric_limits<double>::min()))
                    break;  // J is zero: no direction to move in
                gram.diagonal().array() += {RIDGE!r} * trace;  // learned_constraints.newton.rule.RIDGE
                const Eigen::LLT<Gram> cholesky(gram);
                if (cholesky.info() != Eigen::Success)
                    break;
                const Point step = J.transpose() * cholesky.solve(h);
                bool accepted = false;
                double stepSize = 1.0;
                for (unsigned int halving = 0; halving <= MAX_HALVINGS && !accepted; ++halving, stepSize *= 0.5)
                {{
                    const Point trial = q - stepSize * step;
                    if (!trial.allFinite())
                        continue;
                    Value trialValue;
                    forward(trial, a, trialValue);
                    const double trialNorm = trialValue.squaredNorm();
                    if (trialNorm < norm)  // false for NaN
                    {{
                        q = trial;
                        h = trialValue;
                        backward(a, J);
                        norm = trialNorm;
                        accepted = true;
                    }}
                }}
                if (!accepted)
                    break;  // no step reduces ||h||: stop where Newton is
            }}
            x = q;
            return norm <= squaredTolerance;
        }}

    private:
        using Point = Eigen::Matrix<double, AMBIENT_DIM, 1>;
        using Value = Eigen::Matrix<double, CODIM, 1>;
        using Jacobian = Eigen::Matrix<double, CODIM, AMBIENT_DIM>;
        using Gram = Eigen::Matrix<double, CODIM, CODIM>;

        struct Activations
        {{
{_activation_members(layers)}
        }};

        static void checkSize(const char *method, const char *what, Eigen::Index got, unsigned int expected)
        {{
            if (got != static_cast<Eigen::Index>(expected))
                throw ompl::Exception("{class_name}::" + std::string(method),
                                      std::string(what) + " has size " + std::to_string(got) + ", expected " +
                                          std::to_string(expected) + " (the model was trained with d = " +
                                          std::to_string(AMBIENT_DIM) + ", l = " + std::to_string(CODIM) + ")");
        }}

        static void forward(const Point &q, Activations &a, Value &h)
        {{
{_forward_body(layers)}
        }}

        static void backward(const Activations &a, Jacobian &J)
        {{
{_backward_body(layers)}
        }}

{_parameter_accessors(layers)}    }};
}}  // namespace learned_constraints

#endif  // {guard}
"""


def readme_source(class_name: str, header_name: str, ambient_dim: int, codim: int, description: dict[str, str]) -> str:
    """The exported folder's README.md: what the header is, a complete example and a CMake snippet."""
    about = "\n".join(f"- {label}: {value}" for label, value in description.items())
    return f"""# `{header_name}`: a learned constraint for C++ OMPL

`learned_constraints::{class_name}` is an `ompl::base::Constraint` with ambient dimension d = {ambient_dim}
and l = {codim} constraint(s) h(q) = 0, the learned network's weights baked in. It needs only OMPL (>= 1.4)
and Eigen 3 (C++14); no Python, no torch. It is header-only: copy `{header_name}` into your project.

{about}

It computes `function` (h(x), shape (l,)), `jacobian` (dh/dx, shape (l, d)), `valueAndJacobian` and
`project` (Newton's method as OMPL runs it, each step halved while it does not reduce ||h||: the same
projection as learned-constraints' Python constraint). Use it like any OMPL
constraint, with `ProjectedStateSpace`, `AtlasStateSpace` or `TangentBundleStateSpace`. A complete
program (`main.cpp`) planning on the learned manifold:

```cpp
#include <iostream>
#include <memory>

#include <ompl/base/ConstrainedSpaceInformation.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/base/spaces/constraint/ProjectedStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>

#include "{header_name}"

namespace ob = ompl::base;
namespace og = ompl::geometric;

int main()
{{
    auto constraint = std::make_shared<learned_constraints::{class_name}>();
    auto ambient = std::make_shared<ob::RealVectorStateSpace>({ambient_dim});
    ob::RealVectorBounds bounds({ambient_dim});
    bounds.setLow(-2);  // your configuration space's box
    bounds.setHigh(2);
    ambient->setBounds(bounds);
    auto space = std::make_shared<ob::ProjectedStateSpace>(ambient, constraint);
    auto si = std::make_shared<ob::ConstrainedSpaceInformation>(space);
    og::SimpleSetup setup(si);
    setup.setStateValidityChecker([](const ob::State *) {{ return true; }});  // your collision checker
    setup.setPlanner(std::make_shared<og::RRTConnect>(si));

    // Your start and goal, put exactly on the learned manifold.
    Eigen::VectorXd start = Eigen::VectorXd::Constant({ambient_dim}, -0.5);
    Eigen::VectorXd goal = Eigen::VectorXd::Constant({ambient_dim}, 0.5);
    if (!constraint->project(start) || !constraint->project(goal))
    {{
        std::cerr << "the start or the goal could not be projected onto the learned manifold\\n";
        return 1;
    }}
    ob::ScopedState<> startState(space), goalState(space);
    startState->as<ob::ConstrainedStateSpace::StateType>()->copy(start);
    goalState->as<ob::ConstrainedStateSpace::StateType>()->copy(goal);
    setup.setStartAndGoalStates(startState, goalState);

    if (setup.solve(5.0) != ob::PlannerStatus::EXACT_SOLUTION)
    {{
        std::cerr << "no path found\\n";
        return 1;
    }}
    setup.simplifySolution();
    og::PathGeometric path = setup.getSolutionPath();
    path.interpolate();  // states at most the space's delta apart, all on the manifold
    path.printAsMatrix(std::cout);
    return 0;
}}
```

## CMake

Put `{header_name}` in a folder of your project (here `learned/`) and link OMPL (Debian/Ubuntu:
`apt-get install libompl-dev libeigen3-dev`). `CMakeLists.txt`, linking `libompl` itself (Debian's
`${{OMPL_LIBRARIES}}` also names Boost development libraries that `libompl-dev` does not install):

```cmake
cmake_minimum_required(VERSION 3.10)
project(my_planner CXX)
set(CMAKE_CXX_STANDARD 14)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)  # unoptimised Eigen code is many times slower
endif()
find_package(ompl REQUIRED)  # OMPL_INCLUDE_DIRS (with Eigen's), OMPL_LIBRARY_DIRS
find_library(OMPL_CORE_LIBRARY NAMES ompl HINTS ${{OMPL_LIBRARY_DIRS}})
add_executable(my_planner main.cpp)
target_include_directories(my_planner PRIVATE ${{OMPL_INCLUDE_DIRS}} ${{CMAKE_CURRENT_SOURCE_DIR}}/learned)
target_link_libraries(my_planner ${{OMPL_CORE_LIBRARY}})
```

Then `cmake -S . -B build && cmake --build build && ./build/my_planner`. Without CMake:
`g++ -O2 -std=c++14 -I/usr/include/ompl-1.5 -I/usr/include/eigen3 -Ilearned main.cpp -o my_planner -lompl`.
"""


def export_cpp(model, out_dir: str | os.PathLike, class_name: str | None = None) -> Path:
    """Write a C++ header defining the model as an ``ompl::base::Constraint``, and a README.md.

    Args:
        model: A fitted model with ``mlp_layers()``, ``ambient_dim`` and ``codim`` (an ECoMaNN).
        out_dir: Folder to create (parents too); it may exist only if it is empty.
        class_name: C++ class name (in namespace ``learned_constraints``); ``None``:
            :func:`default_class_name`. The header is ``<class_name>.h``.

    Returns:
        The path of the header.

    Raises:
        InvalidOption: A model kind that cannot be exported (no ``mlp_layers()``, e.g. a VAE),
            ``out_dir`` exists and is a file or a non-empty folder, or a bad class name.
        NotFitted: The model is not fitted.
        InvalidData, DimensionMismatch: Broken layers.
    """
    out_dir = Path(out_dir)
    layers = exportable_layers(model)
    class_name = check_class_name(default_class_name(model) if class_name is None else class_name)
    if out_dir.exists() and not out_dir.is_dir():
        raise InvalidOption(f"Output '{out_dir}' is a file; give a folder to write the header into.")
    if out_dir.is_dir() and any(out_dir.iterdir()):
        raise InvalidOption(
            f"Output folder '{out_dir}' exists and is not empty; choose a new folder (it is created) or empty it."
        )
    description = _description(model)
    header_name = f"{class_name}.h"
    header = header_source(layers, class_name, description)
    readme = readme_source(class_name, header_name, layers[0][0].shape[1], layers[-1][0].shape[0], description)

    created = [parent for parent in [out_dir, *out_dir.parents] if not parent.exists()]
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_write(out_dir / header_name, "w") as handle:
            handle.write(header)
        with atomic_write(out_dir / README_NAME, "w") as handle:
            handle.write(readme)
    except BaseException:
        (out_dir / header_name).unlink(missing_ok=True)
        for folder in created:  # deepest first: leave the file system as it was
            try:
                folder.rmdir()
            except OSError:
                break
        raise
    return out_dir / header_name


def _description(model) -> dict[str, str]:
    try:
        version = metadata.version("learned-constraints")
    except metadata.PackageNotFoundError:
        version = "unknown"
    description = {"model kind": _model_kind(model), "exported by": f"learned-constraints {version}"}
    meta = getattr(model, "dataset_meta_", None) or {}
    if meta.get("name"):
        description["training dataset"] = str(meta["name"])
    if getattr(model, "data_hash_", None):
        description["training data SHA-256"] = str(model.data_hash_)
    return description
