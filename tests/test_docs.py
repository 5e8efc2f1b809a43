"""The README and docs/: short enough to read, every relative link resolves, nothing points outside;
the API reference builds from the docstrings.

Relative links (and images) in README.md and docs/**/*.md must name files or folders of the
repository, and a link's ``#anchor`` into a Markdown file must name one of its headings (GitHub's
slugs). The API reference (docs/api, ``make docs``) covers every public module and builds with
Sphinx under ``-n -W``: a docstring that references a missing object, or is not valid
reStructuredText, fails.
"""

import re
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
MAX_README_LINES = 160
PAGES = [README, *sorted((REPO / "docs").rglob("*.md"))]
FORBIDDEN = ("INTERFACE.md", "../shared")
"""Files outside the repository that no page may mention."""
API_SOURCE = REPO / "docs" / "api"
DOCUMENTED_PACKAGES = ("learned_constraints", "problems", "planners")
"""The import packages the API reference covers, every public module of each."""
AUTOMODULE = re.compile(r"^\.\. automodule:: (\S+)", re.MULTILINE)

LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
"""Inline Markdown links and images: ``[text](target)``, ``![alt](target "title")``."""
REFERENCE = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$", re.MULTILINE)
"""Reference definitions: ``[label]: target``."""
FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.MULTILINE)


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and inline code, where brackets are not links."""
    text = FENCE.sub("", text)
    return re.sub(r"`[^`\n]*`", "", text)


def _links(page: Path) -> list[str]:
    text = _prose(page.read_text(encoding="utf-8"))
    return LINK.findall(text) + REFERENCE.findall(text)


def _is_relative(target: str) -> bool:
    return not re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) and not target.startswith("//")


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    heading = re.sub(r"`([^`]*)`", r"\1", heading)
    heading = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    slugs, seen = set(), {}
    for heading in HEADING.findall(FENCE.sub("", page.read_text(encoding="utf-8"))):
        slug = _slug(heading)
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        slugs.add(slug if count == 0 else f"{slug}-{count}")
    return slugs


def _name(page: Path) -> str:
    return str(page.relative_to(REPO))


def test_the_readme_is_short():
    n_lines = len(README.read_text(encoding="utf-8").splitlines())
    message = f"README.md has {n_lines} lines; keep it to {MAX_README_LINES} and move the rest to docs/."
    assert n_lines <= MAX_README_LINES, message


def test_there_are_pages_beside_the_readme():
    assert len(PAGES) > 2, "docs/ should hold the user guide and the methods page"


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_relative_links_resolve(page):
    broken = []
    for target in _links(page):
        if not _is_relative(target):
            continue
        path_part, _, anchor = target.partition("#")
        destination = (page.parent / unquote(path_part)).resolve() if path_part else page
        if not destination.exists():
            broken.append(f"{target} (no such file)")
        elif not destination.is_relative_to(REPO):
            broken.append(f"{target} (outside the repository)")
        elif anchor and destination.suffix == ".md" and anchor not in _anchors(destination):
            broken.append(f"{target} (no heading '#{anchor}' in {_name(destination)})")
    assert not broken, f"{_name(page)} has broken links: " + "; ".join(broken)


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_nothing_points_outside_the_repository(page):
    text = page.read_text(encoding="utf-8")
    found = [name for name in FORBIDDEN if name in text]
    assert not found, f"{_name(page)} mentions {found}, which is outside the repository"


def _public_modules() -> set[str]:
    """Dotted names of the documented packages' modules and sub-packages, private ones left out."""
    names = set()
    for package in DOCUMENTED_PACKAGES:
        for path in (REPO / package).rglob("*.py"):
            parts = path.relative_to(REPO).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if not any(part.startswith("_") for part in parts):
                names.add(".".join(parts))
    return names


def test_the_api_reference_covers_every_public_module():
    pages = sorted(API_SOURCE.glob("*.rst"))
    documented = {name for page in pages for name in AUTOMODULE.findall(page.read_text(encoding="utf-8"))}
    missing, stale = sorted(_public_modules() - documented), sorted(documented - _public_modules())
    assert not missing, f"Modules without a page in docs/api: {missing}. Add an automodule to its package's page."
    assert not stale, f"docs/api documents modules that do not exist: {stale}."


def test_the_api_reference_builds_without_broken_references(tmp_path):
    """Sphinx as ``make docs`` runs it: every warning (a missing reference target, bad markup) fails."""
    command = [sys.executable, "-m", "sphinx", "-n", "-W", "--keep-going", "-q", "-b", "html"]
    command += ["-d", str(tmp_path / "doctrees"), str(API_SOURCE), str(tmp_path / "html")]
    built = subprocess.run(command, cwd=REPO, capture_output=True, text=True)
    if "No module named sphinx" in built.stderr:
        pytest.fail("Sphinx is not installed: pip install -e '.[docs]' (make setup installs it).")
    assert built.returncode == 0, f"The API reference does not build cleanly:\n{built.stderr}"
    assert (tmp_path / "html" / "ecomann.html").is_file()
