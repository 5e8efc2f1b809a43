"""``docs/results.md``: the page of measured figures, each section written by the script that measures it.

A section is a block between ``<!-- results: NAME -->`` and ``<!-- end: NAME -->``. Writing one
replaces that block (or appends it) and leaves the others as they were; every section records
the command that produced it, the date, the commit and the machine, so that a figure on the page
is regenerated, never retyped. The page is replaced atomically.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
from pathlib import Path

from learned_constraints.atomic_files import atomic_write

REPO = Path(__file__).resolve().parents[1]
RESULTS_PAGE = REPO / "docs" / "results.md"
TITLE = (
    "# Measured results\n\nEach section below is written by the script named in it; rerun the command to refresh it.\n"
)


def _commit() -> str:
    try:
        done = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True)
        # What the measuring scripts write (this page, its figures) does not count as a change.
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                f":!{RESULTS_PAGE.parent.relative_to(REPO).as_posix()}"],
                               cwd=REPO, capture_output=True, text=True)  # fmt: skip
    except OSError:
        return "unknown"
    if done.returncode:
        return "unknown"
    return done.stdout.strip() + (" (with uncommitted changes)" if dirty.stdout.strip() else "")


def machine() -> str:
    """One line: CPU count, processor, operating system and Python."""
    processor = platform.processor() or platform.machine()
    system = f"{platform.system()} {platform.release()}"
    return f"{os.cpu_count()} cores, {processor}, {system}, Python {platform.python_version()}"


def add_write_options(parser: argparse.ArgumentParser) -> None:
    """The measuring scripts' ``--write`` (and the hidden ``--page``, for the tests)."""
    parser.add_argument("--write", action="store_true", help="also write the table into docs/results.md")
    parser.add_argument("--page", type=Path, default=RESULTS_PAGE, help=argparse.SUPPRESS)


def write_section(name: str, command: str, body: str, page: Path = RESULTS_PAGE) -> None:
    """Replace (or append) section ``name`` of ``page`` with ``body`` and its provenance.

    Args:
        name: Section name, one word (e.g. ``startup``).
        command: The command that measured it, as a user would type it.
        body: Markdown: a heading and the figures.
        page: The results page.
    """
    today = datetime.date.today().isoformat()
    block = (
        f"<!-- results: {name} -->\n{body.rstrip()}\n\n"
        f"Measured by `{command}` on {today}, commit {_commit()}, {machine()}.\n<!-- end: {name} -->\n"
    )
    text = page.read_text() if page.is_file() else TITLE
    start, end = f"<!-- results: {name} -->", f"<!-- end: {name} -->\n"
    if start in text and end in text:
        text = text[: text.index(start)] + block + text[text.index(end) + len(end) :]
    else:
        text = text.rstrip("\n") + "\n\n" + block
    page.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(page, "w") as handle:
        handle.write(text)


if __name__ == "__main__":
    sys.exit("Import write_section from the measuring scripts; this module measures nothing itself.")
