"""A config's validation error as one line: ``file: field.path: what is wrong``."""

from __future__ import annotations

from typing import Any, get_args

from pydantic import ValidationError

from gesp_evo.experiment.config.registered import model_tag, tags, union_fields


def _tags(union: Any) -> set[str]:
    """The ``type`` tags of a discriminated union (read off the models: one list of names)."""
    return {model_tag(m) for m in get_args(get_args(union)[0])}


def _without_tags(loc: tuple[Any, ...]) -> list[Any]:
    """``loc`` without the union tags pydantic puts after a field holding a union (a tag is
    dropped only there: a stopper's ``patience`` field stays, whatever stopper is named so)."""
    known, holders = tags(), union_fields()
    out: list[Any] = []
    for i, x in enumerate(loc):
        before = loc[i - 1] if i else None
        if isinstance(before, int) and i >= 2:
            before = loc[i - 2]  # a list of unions: stoppers.0.gesp
        if x in known and (i == 0 or before in holders):  # i == 0: a union validated alone
            continue
        out.append(x)
    return out


def format_error(exc: ValidationError, source: str) -> str:
    """One line: ``file: field.path: what is wrong``. Union tags (every registered ``type``)
    are dropped from the path: ``stopper.patience``, not ``stopper.plateau.patience``."""
    errors = exc.errors()
    err = errors[0]
    loc = ".".join(str(x) for x in _without_tags(err["loc"]))
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        msg = "unknown field"
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{source}: {loc}: {msg}{more}" if loc else f"{source}: {msg}{more}"
