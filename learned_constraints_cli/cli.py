"""The ``learned-constraints`` command line: a thin layer over the library.

``COMMANDS`` lists the sub-commands with their one-line help. Each lives in
``learned_constraints_cli/commands/<name>.py``, which provides ``add_arguments(parser)``: it gives
the sub-parser its description and arguments and sets ``run(args) -> int``. Only the module of the
command being run is imported.
Exit status: 0 success, 1 the job ran but did not succeed (no plan found), 2 bad input or usage
(one line on stderr, no traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from learned_constraints.exceptions import LearnedConstraintsError, unknown_name_error

COMMANDS: dict[str, str] = {
    "dataset": "generate a dataset (.npz of on-constraint configurations with metadata)",
    "train": "learn a constraint from on-manifold samples and save the model",
    "evaluate": "projection success and Table I statistics of a learned model on a dataset",
    "plan": "plan a problem with SMP (an OMPL solve on each manifold, chained)",
    "benchmark": "benchmark problems with analytic and learned constraints (OMPL log, CSV, summary)",
    "export": "write a model as a self-contained C++ ompl::base::Constraint header",
}
"""Sub-command name -> its one-line help in ``learned-constraints --help``, in that order."""


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line on stderr and exit status 2."""

    def error(self, message: str) -> None:
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        sys.exit(2)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser: every sub-command with its help, and the arguments of ``command``.

    Args:
        command: The sub-command whose module is imported to add its description, arguments and
            ``run``; ``None``: none (enough for ``--help``, not to run a command).

    Raises:
        UnknownName: ``command`` is not in :data:`COMMANDS`.
    """
    if command is not None and command not in COMMANDS:
        raise unknown_name_error("command", command, COMMANDS)
    parser = _OneLineParser(
        prog="learned-constraints",
        description="Learn equality constraints from demonstrations and plan on them with OMPL.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    for name, help_text in COMMANDS.items():
        subparser = subparsers.add_parser(name, help=help_text)
        if name == command:
            # The one deferred import: the command modules import torch, MuJoCo and OMPL at their
            # top, and `learned-constraints --help` and an analytic `plan` must not pay for torch
            # (benchmarks/startup.py measures both), so only the command being run is imported.
            module = importlib.import_module(f"learned_constraints_cli.commands.{name}")
            module.add_arguments(subparser)
    return parser


def _command_in(argv: Sequence[str]) -> str | None:
    """The sub-command ``argv`` runs: its first word that is not an option, if it names one."""
    word = next((word for word in argv if not word.startswith("-")), None)
    return word if word in COMMANDS else None


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = sys.argv[1:] if argv is None else argv
    command = _command_in(argv)
    try:
        parser = build_parser(command)
        args = parser.parse_args(argv)
        return int(args.run(args))
    except LearnedConstraintsError as error:
        sys.stderr.write(f"learned-constraints {command}: error: {error}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"learned-constraints {command}: interrupted; earlier files are left as they were.\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
