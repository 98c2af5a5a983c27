"""The documentation is self-contained: links resolve, and no file cites an outside document.

Modules, tests, benchmarks and configs point to ``docs/`` pages (or state the fact) instead of
naming sections of notes that live outside the repository.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC_PAGES = sorted((ROOT / "docs").glob("*.md"))
SOURCES = sorted(
    p for folder in ("gesp_evo", "tests", "benchmarks", "configs")
    for p in (ROOT / folder).rglob("*")
    if p.suffix in (".py", ".yaml", ".c") and p.is_file() and p != Path(__file__).resolve()
)

#: Citations of documents outside the repository: "spec 2.1", "spec section 4", "the spec's",
#: the outside notes by name, a design note's sections.
OUTSIDE = re.compile(
    r"spec (section|sections|appendix|table|\d)|spec's|arena_nipes|modular2d_lsystem"
    r"|ecosystem\.md|DESIGN(\.md)? section|/work/shared",
    re.IGNORECASE,
)
#: Files still citing outside notes, to be reworded with the experiment/learner refactor; remove
#: an entry once its file is clean (the test below insists).
PENDING: set[str] = set()


def test_no_file_cites_a_document_outside_the_repository():
    offenders = []
    for path in SOURCES:
        rel = path.relative_to(ROOT).as_posix()
        hits = [f"{rel}:{n}: {line.strip()}"
                for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
                if OUTSIDE.search(line)]
        if rel in PENDING:
            assert hits, f"{rel} is clean now: remove it from PENDING"
        else:
            offenders += hits
    assert not offenders, "\n".join(offenders)


def test_every_docs_page_mentioned_in_the_sources_exists():
    mentioned = set()
    for path in SOURCES:
        mentioned.update(re.findall(r"docs/([\w-]+\.md)", path.read_text(encoding="utf-8")))
    assert mentioned, "no source points to docs/ any more?"
    missing = sorted(m for m in mentioned if not (ROOT / "docs" / m).is_file())
    assert not missing, missing


@pytest.mark.parametrize("page", [ROOT / "README.md", *DOC_PAGES], ids=lambda p: p.name)
def test_relative_links_resolve(page: Path):
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8"))
    local = [link for link in links if not re.match(r"[a-z]+://", link)]
    missing = [link for link in local if not (page.parent / link).exists()]
    assert not missing, f"{page.name}: broken links {missing}"


def test_the_readme_links_every_docs_page():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    index = (ROOT / "docs" / "README.md").read_text(encoding="utf-8")
    for page in DOC_PAGES:
        if page.name != "README.md":
            assert f"docs/{page.name}" in readme, page.name
            assert f"({page.name})" in index, page.name
