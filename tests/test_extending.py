"""docs/extending.md runs as printed: every Python block in order (one namespace, as a reader
pastes them), each one's output equal to the ``text`` block after it; the plugin package's
module, config and commands run as given, and its ``pyproject.toml`` names the module."""

from __future__ import annotations

import contextlib
import io
import shlex
import sys
import tomllib
from pathlib import Path

import pytest

from gesp_evo.cli import main
from gesp_evo.experiment.config import registered
from tests.doc_blocks import fenced_blocks, shell_lines

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "extending.md"
BLOCKS = fenced_blocks(PAGE.read_text(encoding="utf-8"))
SECTIONS = ["From Python", "A stopper", "A body stopper", "A learner", "A world",
            "A plugin package"]


@pytest.fixture
def reader_dir(tmp_path, monkeypatch):
    """A fresh directory holding the repository's configs; the registry restored after."""
    saved = {kind: dict(table) for kind, table in registered.TABLES.items()}
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("my_plugin", None)
    for kind, table in saved.items():
        registered.TABLES[kind].clear()
        registered.TABLES[kind].update(table)
    registered._rebuild()


def test_the_page_has_its_sections_in_order():
    heads = [line[3:] for line in PAGE.read_text().splitlines() if line.startswith("## ")]
    assert heads[:len(SECTIONS)] == SECTIONS
    langs = [lang for lang, _ in BLOCKS]
    assert set(langs) <= {"python", "text", "yaml", "bash", "toml"}, langs


def test_every_example_runs_as_printed(reader_dir, capsys):
    namespace: dict = {"__name__": "__extending__"}
    ran = files = 0
    for k, (lang, body) in enumerate(BLOCKS):
        if lang == "python" and body.startswith("# ") and body.split("\n")[0].endswith(".py"):
            (reader_dir / body.split("\n")[0][2:]).write_text(body)  # a module to import
            files += 1
        elif lang == "python":
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                exec(compile(body, f"docs/extending.md python block {k}", "exec", dont_inherit=True),
                     namespace)
            assert BLOCKS[k + 1][0] == "text", f"block {k} has no output block after it"
            assert out.getvalue() == BLOCKS[k + 1][1], f"block {k}"
            ran += 1
        elif lang == "yaml":
            (reader_dir / "my_experiment.yaml").write_text(body)
        elif lang == "bash":
            for line in shell_lines(body):
                args = shlex.split(line)
                assert args[0] == "gesp-evo"
                capsys.readouterr()
                assert main(args[1:]) == 0, capsys.readouterr().err
                if args[1] == "schema":
                    assert '"StalledConfig"' in capsys.readouterr().out
            ran += 1
        elif lang == "toml":
            eps = tomllib.loads(body)["project"]["entry-points"]["gesp_evo.plugins"]
            assert all((reader_dir / f"{m}.py").is_file() for m in eps.values())
    assert (ran, files) == (6, 1)
    assert (reader_dir / "runs" / "stalled" / "run.db").is_file()


def test_the_errors_the_page_quotes_are_the_ones_given(reader_dir, capsys):
    assert main(["run", "x.yaml", "--plugin", "my_plugn"]) == 2
    assert capsys.readouterr().err == "gesp-evo: error: --plugin: no module named 'my_plugn'\n"
    assert "--plugin: no module named 'my_plugn'" in PAGE.read_text()
