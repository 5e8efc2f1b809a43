"""``learned-constraints export MODEL --format cpp --out DIR``: a trained model for C++ OMPL users."""

from __future__ import annotations

import argparse
import sys

from learned_constraints.checkpoints import load
from learned_constraints.export.cpp import export_cpp

FORMATS = ("cpp",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``export`` sub-parser's description, arguments and ``run``."""
    parser.description = (
        "Write DIR/<CLASS>.h, a header-only ompl::base::Constraint with the network's weights "
        "baked in (needs only OMPL and Eigen), and DIR/README.md with a CMake snippet. "
        "Models that are one tanh MLP (ECoMaNN) can be exported; VAEs cannot yet."
    )
    parser.add_argument("model", metavar="MODEL", help="a model file written by `learned-constraints train`")
    parser.add_argument("--format", choices=FORMATS, default="cpp", help="output format (default: cpp)")
    parser.add_argument(
        "--out", required=True, metavar="DIR", help="output folder; created if missing, must be empty if it exists"
    )
    parser.add_argument(
        "--class-name",
        default=None,
        metavar="NAME",
        help="C++ class name in namespace learned_constraints (default: Learned<Dataset>Constraint)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    model = load(args.model)
    header = export_cpp(model, args.out, class_name=args.class_name)
    sys.stdout.write(
        f"wrote {header} and {header.parent / 'README.md'} (class learned_constraints::{header.stem}, "
        f"d={model.ambient_dim}, l={model.codim})\n"
    )
    return 0
