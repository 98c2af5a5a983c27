"""The one exception tree (gesp_evo.errors): one root the CLI catches, a class per kind of misuse."""

from __future__ import annotations

import importlib

import pytest

import gesp_evo.cli as cli
from gesp_evo import errors
from gesp_evo.errors import GespEvoError

#: the kinds that were ValueErrors before the tree, so ``except ValueError`` still catches them
VALUE_ERRORS = ["StopperError", "BodySpecError", "ArenaSpecError", "TerrainError", "EncodingError",
                "LearnerError", "PolicyShapeError"]
OTHERS = ["ConfigError", "StoreError", "MissingExtraError", "ClusterError"]


@pytest.mark.parametrize("name", VALUE_ERRORS + OTHERS)
def test_every_kind_derives_from_the_root(name):
    cls = getattr(errors, name)
    assert issubclass(cls, GespEvoError)
    assert issubclass(cls, ValueError) == (name in VALUE_ERRORS)
    assert name in errors.__all__


@pytest.mark.parametrize("module, name", [
    ("gesp_evo.stopping", "StopperError"),
    ("gesp_evo.encodings", "EncodingError"),
    ("gesp_evo.environments.modular2d", "BodySpecError"),
    ("gesp_evo.environments.modular2d", "TerrainError"),
])
def test_the_public_re_exports_are_the_tree_s_classes(module, name):
    assert getattr(importlib.import_module(module), name) is getattr(errors, name)


def test_the_old_user_error_module_is_gone():
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("gesp_evo.experiment.errors")


def test_injected_faults_stay_out_of_the_tree():
    from gesp_evo.experiment.faults import InjectedFault

    assert not issubclass(InjectedFault, GespEvoError)


@pytest.mark.parametrize("name", VALUE_ERRORS + OTHERS)
def test_the_cli_prints_any_kind_as_one_line_and_exits_2(name, monkeypatch, capsys):
    def fails(args):
        raise getattr(errors, name)(f"{name}: what and where")

    monkeypatch.setattr(cli, "cmd_report", fails)
    assert cli.main(["report", "nowhere"]) == 2
    assert capsys.readouterr().err == f"gesp-evo: error: {name}: what and where\n"


def test_the_cli_lets_a_bug_through(monkeypatch):
    def bug(args):
        raise ValueError("a plain ValueError is a bug, not misuse")

    monkeypatch.setattr(cli, "cmd_report", bug)
    with pytest.raises(ValueError, match="a plain ValueError is a bug"):
        cli.main(["report", "nowhere"])
