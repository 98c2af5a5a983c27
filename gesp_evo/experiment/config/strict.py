"""The base of every config model: unknown fields refused, values frozen, docstrings described.

Every model forbids unknown fields, so a typo is an error that names the field and the file; an
attribute's docstring is its description (``gesp-evo schema`` and the docs' config reference).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)
