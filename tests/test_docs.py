"""The documentation is self-contained and agrees with itself and with the package.

Links resolve (to a file or to a page the site generates), no file cites an outside document,
every measured figure is quoted on one page only (docs/benchmarks.md, with its command), the
lists of shipped arenas, arena grid sizes and learners match the package, and a docstring that
names a test file names one that exists.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC_PAGES = sorted((ROOT / "docs").rglob("*.md"))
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


def _generated_pages() -> set[Path]:
    """The pages docs/hooks.py generates (they exist only in the built site)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    assert spec is not None and spec.loader is not None
    hooks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hooks)
    names = ["reference/config.md", "reference/cli.md", *hooks.api_pages()]
    return {(ROOT / "docs" / n).resolve() for n in names}


GENERATED = _generated_pages()


@pytest.mark.parametrize("page", [ROOT / "README.md", *DOC_PAGES],
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page: Path):
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8"))
    local = [link for link in links if not re.match(r"[a-z]+://", link)]
    missing = [link for link in local if not (page.parent / link).exists()
               and (page.parent / link).resolve() not in GENERATED]
    assert not missing, f"{page.name}: broken links {missing}"


def test_the_docs_index_links_every_page_and_the_readme_links_the_index():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    index = (ROOT / "docs" / "README.md").read_text(encoding="utf-8")
    assert "(docs/README.md)" in readme
    for page in [*DOC_PAGES, *GENERATED]:
        rel = page.relative_to((ROOT / "docs").resolve() if page in GENERATED else ROOT / "docs")
        if rel.name != "README.md" and not rel.as_posix().startswith("reference/api/"):
            assert f"({rel.as_posix()})" in index, rel
    assert "(reference/api/index.md)" in index


def test_every_page_is_in_the_site_navigation():
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in [*DOC_PAGES, *GENERATED]:
        rel = page.relative_to((ROOT / "docs").resolve() if page in GENERATED
                               else ROOT / "docs").as_posix()
        assert f": {rel}" in nav or f"- {rel}" in nav, f"{rel} is not in mkdocs.yml's nav"


#: pages where a measured figure may be quoted (the others link docs/benchmarks.md)
FIGURES_PAGE = ROOT / "docs" / "benchmarks.md"


def test_every_measured_figure_is_quoted_on_one_page():
    text = FIGURES_PAGE.read_text(encoding="utf-8")
    figures = re.findall(r"\*\*(about )?([\d.,]+x?)( slower)?\*\*", text)
    assert len(figures) >= 3, "benchmarks.md marks each measured figure in bold"
    assert "```bash" in text  # and says which command produced them
    others = [ROOT / "README.md", *(p for p in DOC_PAGES if p != FIGURES_PAGE)]
    for _, figure, _ in figures:
        pattern = re.compile(rf"(?<![\w.]){re.escape(figure)}(?![\w.])")
        quoting = [p.name for p in others if pattern.search(p.read_text(encoding="utf-8"))]
        assert not quoting, f"{figure} is quoted in {quoting}: link docs/benchmarks.md instead"


def test_the_shipped_arenas_named_in_the_docs_are_the_packages():
    shipped = {p.stem for p in (ROOT / "gesp_evo" / "data" / "arenas").glob("*.yaml")}
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    sentence = readme.split("The shipped arenas are", 1)[1].split(";", 1)[0]
    assert set(re.findall(r"`(\w+)`", sentence)) == shipped
    arena_doc = (ROOT / "docs" / "arena.md").read_text(encoding="utf-8")
    section = arena_doc.split("## The shipped arenas", 1)[1].split("\n## ", 1)[0]
    assert set(re.findall(r"^- \*\*`(\w+)`\*\*", section, re.MULTILINE)) == shipped


def test_the_arena_grid_sizes_in_the_docs_are_the_files():
    import yaml

    grids = {p.stem: yaml.safe_load(p.read_text())["grid"]
             for p in (ROOT / "gesp_evo" / "data" / "arenas").glob("*.yaml")}
    arena_doc = (ROOT / "docs" / "arena.md").read_text(encoding="utf-8")
    section = arena_doc.split("## The shipped arenas", 1)[1].split("\n## ", 1)[0]
    for name, grid in grids.items():
        entry = section.split(f"**`{name}`**", 1)[1].split("\n- **", 1)[0]
        said = re.findall(r"(\d+) × \1 grid", entry)
        assert said in ([], [str(grid)]), f"{name}: docs say {said}, the file {grid}"
        if grid != 8:  # the default every other page quotes (8 x 8)
            assert said == [str(grid)], f"{name}: its {grid} x {grid} grid is not said"


def test_the_learners_named_in_the_readme_are_the_configs():
    from gesp_evo.experiment.config import LearnerConfig, _tags

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    sentence = readme.split("a `learner` (", 1)[1].split(", with a `censoring`", 1)[0]
    assert set(re.findall(r"`(\w+)`", sentence)) == _tags(LearnerConfig)


def test_a_test_file_a_source_names_exists():
    named = {}
    for path in SOURCES:
        for name in re.findall(r"tests/(test_\w+\.py)", path.read_text(encoding="utf-8")):
            named.setdefault(name, path.relative_to(ROOT).as_posix())
    assert named, "no source names a test file any more?"
    missing = {n: where for n, where in named.items() if not (ROOT / "tests" / n).is_file()}
    assert not missing, missing
