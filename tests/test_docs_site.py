"""The documentation site builds with ``mkdocs build --strict`` (no broken link, no missing
reference), and its generated references are complete: every field of every config model on
the config page, every subcommand and flag on the command-line page."""

from __future__ import annotations

import argparse
import html
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.requirements import require_module

ROOT = Path(__file__).resolve().parents[1]
require_module("mkdocs", "docs")
require_module("mkdocstrings", "docs")


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: one worker builds the site once for every test of this file (a build takes ~10-20 s)
pytestmark = pytest.mark.xdist_group("docs_site")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f",
                        str(ROOT / "mkdocs.yml"), "-d", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300,
                       env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"})
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def _text(page: Path) -> str:
    return html.unescape(re.sub(r"<[^>]+>", " ", page.read_text(encoding="utf-8")))


def test_every_config_field_is_on_the_config_page(site):
    from gesp_evo.experiment.config import ExperimentConfig, SuiteConfig

    hooks = _hooks()
    models = hooks.config_models()
    assert ExperimentConfig in models and SuiteConfig in models and len(models) >= 25
    names = {m.__name__ for m in models}
    assert {"GESPConfig", "NestedConfig", "NIPESConfig", "NEATConfig", "ArenaTask"} <= names
    page = (site / "reference" / "config" / "index.html").read_text(encoding="utf-8")
    sections = re.split(r'<h2 id="', page)[1:]
    by_model = {s.split('"', 1)[0]: html.unescape(re.sub(r"<[^>]+>", " ", s)) for s in sections}
    for model in models:
        text = by_model[model.__name__.lower()]
        for name, field in model.model_fields.items():
            assert f" {field.alias or name} " in text, f"{model.__name__}.{name}"
            if field.description:
                wanted = "".join(field.description.replace("``", "").split())[:40]
                assert wanted in "".join(text.split()), f"{model.__name__}.{name}"


def test_every_config_field_has_a_description():
    from gesp_evo.experiment import config

    missing = [f"{m.__name__}.{n}" for m in _hooks().config_models()
               if m.__module__ == config.__name__
               for n, f in m.model_fields.items() if not f.description]
    assert not missing, missing


def _walk(parser: argparse.ArgumentParser, path: str):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, f"{path} {name}")


def test_every_subcommand_and_flag_is_on_the_cli_page(site):
    from gesp_evo.cli import build_parser

    text = " ".join(_text(site / "reference" / "cli" / "index.html").split())
    commands = list(_walk(build_parser(), "gesp-evo"))
    assert {"gesp-evo schema", "gesp-evo arena show", "gesp-evo compare"} <= {c for c, _ in commands}
    for command, parser in commands:
        section = text.split(f" {command} ", 1)
        assert len(section) == 2, command
        for action in parser._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert flag in text, f"{command} {flag}"


def test_readme_sections_appear_in_place_with_working_links(site):
    concepts = _text(site / "concepts" / "index.html")
    assert "Stopper contract." in concepts and "Modification 1" in concepts
    page = (site / "concepts" / "index.html").read_text(encoding="utf-8")
    assert 'href="../stopping/"' in page  # the README's docs/stopping.md, as a site link
    assert "--8<--" not in page


def test_an_unknown_readme_section_fails_the_build():
    with pytest.raises(KeyError, match="README.md has no section 'nope'"):
        _hooks().readme_section("nope")


def test_the_api_reference_has_a_page_per_layer(site):
    for layer in ("stopping", "experiment", "analysis"):
        text = _text(site / "reference" / "api" / layer / "index.html")
        assert f"gesp_evo.{layer}" in text
    assert "load" in _text(site / "reference" / "api" / "analysis" / "index.html")
