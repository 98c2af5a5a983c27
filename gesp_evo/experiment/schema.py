"""The JSON schema of experiment and suite files, generated from the pydantic models.

The models in :mod:`gesp_evo.experiment.config` are the one source of every field, type, default
and bound; this module only renders them for editors (the YAML language server) and for the
documentation's config reference. ``gesp-evo schema experiment|suite`` prints it.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from gesp_evo.experiment.config import ExperimentConfig, SuiteConfig

#: what ``gesp-evo schema`` can print, by the name it takes on the command line
KINDS: dict[str, type[BaseModel]] = {"experiment": ExperimentConfig, "suite": SuiteConfig}

_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def json_schema(kind: str = "experiment") -> dict[str, Any]:
    """The JSON schema (draft 2020-12) of a ``kind`` file, as the models validate it.

    Unknown fields are refused (``additionalProperties: false``), as the loader refuses them.
    Checks that need code (a registered encoding, ``t_grace < t_max``) stay the loader's: a file
    the schema accepts may still get a one-line error from ``gesp-evo run``.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown schema {kind!r} (known: {', '.join(KINDS)})")
    schema = KINDS[kind].model_json_schema(mode="validation")
    return {**schema, "$schema": _DIALECT, "title": f"gesp-evo {kind} file"}
