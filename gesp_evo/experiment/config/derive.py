"""A config model derived from a constructor: its annotated parameters become the fields.

``derive_model("plateau", Plateau)`` gives a strict model with ``type: Literal["plateau"]`` and
one field per parameter of ``Plateau.__init__``: its annotation (bounds through
``typing.Annotated[int, Field(gt=0)]`` or ``annotated_types``), its default (none: required)
and its description from the docstring's ``Args:`` section; the class docstring's first
paragraph describes ``type``. Parameters the platform fills (``direction``, ``t_max``, a
learner's ``rng`` ...) are left out, so a user writes no pydantic model unless they want one.
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
import typing
from typing import Any, Literal

from pydantic import BaseModel, Field, create_model

from gesp_evo.errors import ConfigError
from gesp_evo.experiment.config.strict import Strict


def derive_model(name: str, cls: type, platform: tuple[str, ...], kind: str,
                 base: type[BaseModel] = Strict, origin: str | None = None) -> type[BaseModel]:
    """The config model of ``cls`` registered as ``kind`` type ``name`` (by the module
    ``origin``, which a worker process imports to unpickle a config of it).

    Raises:
        ConfigError: a parameter that cannot be a config field (``*args``, ``**kwargs``, a
            name clashing with ``type``).
    """
    init = cls.__init__  # type: ignore[misc]
    try:
        hints = typing.get_type_hints(init, include_extras=True)
    except Exception as exc:  # an annotation naming what the module does not define
        raise ConfigError(f"register_{kind}: {cls.__qualname__}.__init__'s annotations do not "
                          f"resolve: {exc}") from None
    docs = _arg_docs(cls.__doc__ or "") | _arg_docs(init.__doc__ or "")
    fields: dict[str, Any] = {"type": (Literal[name], Field(description=_summary(cls)))}
    for p in list(inspect.signature(init).parameters.values())[1:]:
        if p.name in platform:
            continue
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            raise ConfigError(f"register_{kind}: {cls.__qualname__}.__init__ takes "
                              f"{'*' if p.kind == p.VAR_POSITIONAL else '**'}{p.name}, which a "
                              "config cannot fill; give a model (model=...)")
        if p.name == "type":
            raise ConfigError(f"register_{kind}: {cls.__qualname__}.__init__'s parameter "
                              "'type' clashes with the config's tag")
        default = ... if p.default is p.empty else p.default
        fields[p.name] = (hints.get(p.name, Any), Field(default, description=docs.get(p.name)))
    title = "".join(part[:1].upper() + part[1:] for part in re.split(r"[_\W]+", name))
    model = create_model(f"{title}Config", __base__=base, __doc__=cls.__doc__, **fields)
    model.__module__ = cls.__module__
    where = origin or cls.__module__

    def reduce(self: BaseModel) -> tuple[Any, ...]:
        # a config of a derived model pickles by name: unpickled (in a worker process) after
        # importing the module that registered it
        return (rebuilt, (kind, name, where, self.model_dump(by_alias=True)))

    model.__reduce__ = reduce  # type: ignore[assignment, method-assign]
    return model


def rebuilt(kind: str, name: str, origin: str, data: dict[str, Any]) -> BaseModel:
    """A pickled config of a derived model, validated again by its registered model."""
    from gesp_evo.experiment.config.registered import TABLES

    if name not in TABLES[kind] and origin not in sys.modules:
        try:
            importlib.import_module(origin)
        except ImportError:
            pass
    return TABLES[kind][name].model.model_validate(data)


def _summary(cls: type) -> str | None:
    """The first paragraph of a class's docstring, on one line."""
    doc = inspect.getdoc(cls)
    if not doc or cls.__doc__ is None:
        return None
    return " ".join(doc.split("\n\n")[0].split())


def _arg_docs(doc: str) -> dict[str, str]:
    """``name -> description`` of a Google-style ``Args:`` section."""
    out: dict[str, str] = {}
    inside, current, indent = False, "", 0
    for line in inspect.cleandoc(doc).splitlines():
        if re.match(r"^(Args|Arguments|Parameters):\s*$", line):
            inside, current = True, ""
            continue
        if not inside or not line.strip():
            continue
        depth = len(line) - len(line.lstrip())
        if depth == 0:
            break  # the next section
        m = re.match(r"^\s+(\w+)(?:\s*\([^)]*\))?:\s*(.*)$", line)
        if m and (not current or depth <= indent):
            current, indent = m.group(1), depth
            out[current] = m.group(2).strip()
        elif current:
            out[current] = (out[current] + " " + line.strip()).strip()
    return {k: v for k, v in out.items() if v}
