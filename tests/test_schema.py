"""``gesp-evo schema``: the JSON schema an editor validates config files with.

It is generated from the pydantic models, so it must accept every shipped config and suite and,
like the loader, refuse a field the models do not know.
"""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
import yaml

from gesp_evo.cli import main

ROOT = Path(__file__).resolve().parents[1]
SUITES = sorted((ROOT / "configs" / "suites").glob("*.yaml"))
EXPERIMENTS = sorted(p for p in (ROOT / "configs").rglob("*.yaml") if p not in SUITES)


def _schema(kind: str, capsys: pytest.CaptureFixture[str]) -> dict:
    assert main(["schema", kind]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def schemas() -> dict[str, dict]:
    from gesp_evo.experiment.schema import json_schema

    return {kind: json_schema(kind) for kind in ("experiment", "suite")}


@pytest.fixture(scope="module")
def validators(schemas) -> dict[str, jsonschema.Draft202012Validator]:
    return {kind: jsonschema.Draft202012Validator(s) for kind, s in schemas.items()}


def test_the_command_prints_the_library_schema(capsys, schemas):
    assert _schema("experiment", capsys) == schemas["experiment"]
    assert _schema("suite", capsys) == schemas["suite"]
    assert schemas["experiment"]["title"] == "gesp-evo experiment file"
    jsonschema.Draft202012Validator.check_schema(schemas["experiment"])
    jsonschema.Draft202012Validator.check_schema(schemas["suite"])


def test_there_are_shipped_files_to_check():
    assert len(SUITES) >= 5 and len(EXPERIMENTS) >= 40


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: p.relative_to(ROOT / "configs").as_posix())
def test_every_shipped_experiment_validates(path: Path, validators):
    validators["experiment"].validate(yaml.safe_load(path.read_text()))


@pytest.mark.parametrize("path", SUITES, ids=lambda p: p.name)
def test_every_shipped_suite_validates(path: Path, validators):
    validators["suite"].validate(yaml.safe_load(path.read_text()))


def test_an_unknown_field_is_refused(schemas):
    data = yaml.safe_load((ROOT / "configs" / "modular2d" / "lsystem_gesp.yaml").read_text())
    with pytest.raises(jsonschema.ValidationError, match="'budjet' was unexpected"):
        jsonschema.validate({**data, "budjet": {"steps": 10}}, schemas["experiment"])
    data["stopper"]["t_grase"] = 10  # inside a tagged union: the GESP branch names it
    errors = list(jsonschema.Draft202012Validator(schemas["experiment"]).iter_errors(data))
    assert len(errors) == 1
    assert any("'t_grase' was unexpected" in e.message for e in errors[0].context)
    suite = yaml.safe_load(SUITES[0].read_text())
    with pytest.raises(jsonschema.ValidationError, match="'seed' was unexpected"):
        jsonschema.validate({**suite, "seed": [0]}, schemas["suite"])


def test_a_wrong_type_and_a_bound_are_refused(schemas):
    data = yaml.safe_load((ROOT / "configs" / "modular2d" / "lsystem_gesp.yaml").read_text())
    with pytest.raises(jsonschema.ValidationError, match="-5 is less than or equal to the minimum"):
        jsonschema.validate({**data, "budget": {"steps": -5}}, schemas["experiment"])
    with pytest.raises(jsonschema.ValidationError, match="'many' is not of type 'integer'"):
        jsonschema.validate({**data, "seed": "many"}, schemas["experiment"])


def test_an_unknown_kind_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["schema", "arena"])
    assert exc.value.code == 2
    assert "invalid choice: 'arena'" in capsys.readouterr().err
