"""The registered kinds a config can name: stopper, learner and task types, by their ``type``.

One table per kind; each entry is a config model (its ``type`` field the tag ``Literal``), what
it builds (a class, or ``"module:Class"`` imported on first use) and the kind's flags. The
discriminated unions the experiment model validates ``stopper``, ``learner`` and ``task``
against are read off these tables, and a model whose fields hold such a union says so with
:func:`depends`: registering a new kind after the models exist rebuilds them, so a stopper
registered by a plugin is a valid ``stopper.type`` (and shows in ``gesp-evo schema``) at once.

This module knows no shipped kind: ``stoppers.py``, ``learners.py`` and ``tasks.py`` register
theirs exactly as a plugin registers its own.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel, Field

from gesp_evo.errors import ConfigError

#: the kinds of the tables, as a config names their field
KINDS = ("stopper", "learner", "task")


@dataclass(frozen=True)
class Entry:
    """One registered type."""

    #: the ``type`` tag a config names it by
    name: str
    #: its config model (``type: Literal[name]`` and its parameters)
    model: type[BaseModel]
    #: what it builds: a class, or ``"module:Class"`` imported when first built
    target: Any
    #: learners and tasks: ``(cfg, ...) -> object``, or ``"module:function"`` (None: the
    #: platform's generic construction from the config's fields)
    build: Any = None
    #: learners: candidates are genomes of any registered encoding (it can evolve bodies)
    genomes: bool = False
    #: tasks: bodies can be evolved with a learned controller (a nested run)
    bodies: bool = False
    #: stoppers: watches a body's learning curve only (``nested.body_stopper``)
    body: bool = False

    def resolved(self) -> Any:
        """``target`` itself (imported, when registered as ``"module:Class"``)."""
        return load(self.target)

    def builder(self) -> Callable[..., Any] | None:
        """``build`` itself (imported, when registered as ``"module:function"``)."""
        return None if self.build is None else load(self.build)


def load(target: Any) -> Any:
    """An object given as itself or as ``"module:attribute"``."""
    if not isinstance(target, str):
        return target
    module, _, attr = target.partition(":")
    value: Any = importlib.import_module(module)
    for part in attr.split("."):
        value = getattr(value, part)
    return value


TABLES: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}
#: (model, field, annotation factory): fields holding a registered union, in definition order
_DEPENDENTS: list[tuple[type[BaseModel], str, Callable[[], Any]]] = []


def add(kind: str, entry: Entry) -> None:
    """Register ``entry`` as a ``kind`` type (the same entry again is a no-op).

    Raises:
        ConfigError: the name is taken by another entry, or the model's ``type`` field is not
            ``Literal[name]``.
    """
    table = TABLES[kind]
    tag = model_tag(entry.model)
    if tag != entry.name:
        raise ConfigError(f"register_{kind}: {entry.model.__name__}.type must be "
                          f"Literal[{entry.name!r}], got {tag!r}")
    old = table.get(entry.name)
    if old == entry:
        return
    if old is not None:
        raise ConfigError(f"register_{kind}: {kind} type {entry.name!r} is already registered "
                          f"({_origin(old)})")
    table[entry.name] = entry
    _rebuild()


def _origin(entry: Entry) -> str:
    target = entry.target
    if isinstance(target, str):
        return target
    return f"{target.__module__}:{target.__qualname__}"


def model_tag(model: type[BaseModel]) -> Any:
    """The tag of a model's ``type: Literal[tag]`` field (None if it has none)."""
    field = model.model_fields.get("type")
    if field is None or get_origin(field.annotation) is not Literal:
        return None
    args = get_args(field.annotation)
    return args[0] if len(args) == 1 else None


def union(kind: str, *extra: type[BaseModel]) -> Any:
    """The discriminated union of every registered ``kind`` model (and ``extra`` ones)."""
    models = tuple(e.model for e in TABLES[kind].values()) + extra
    return Annotated[Union[models], Field(discriminator="type")]  # noqa: UP007 (a tuple)


def depends(model: type[BaseModel], field: str, annotation: Callable[[], Any]) -> None:
    """``model.field`` holds ``annotation()`` (from now on: the model is rebuilt at once), rebuilt
    whenever a kind is registered."""
    _DEPENDENTS.append((model, field, annotation))
    _set(model, field, annotation)
    model.model_rebuild(force=True)


def _set(model: type[BaseModel], name: str, annotation: Callable[[], Any]) -> None:
    model.model_fields[name].annotation = annotation()


def _rebuild() -> None:
    """Every dependent model again, on the tables as they are now (models in the order they
    were defined, so a model is rebuilt after the models it holds)."""
    models: list[type[BaseModel]] = []
    for model, name, annotation in _DEPENDENTS:
        _set(model, name, annotation)
        if model not in models:
            models.append(model)
    for model in models:
        model.model_rebuild(force=True)


def union_fields() -> set[str]:
    """The names of the fields that hold a registered union (``stopper``, ``task`` ...)."""
    return {name for _, name, _ in _DEPENDENTS}


def tags() -> set[str]:
    """Every registered tag (what a one-line error leaves out of a field's path)."""
    return {name for table in TABLES.values() for name in table} | {"any_of"}


def genome_learner_types() -> tuple[str, ...]:
    """The learners whose candidates are genomes (the ones that can evolve bodies)."""
    return tuple(name for name, e in TABLES["learner"].items() if e.genomes)


def nested_tasks() -> tuple[str, ...]:
    """The task types whose bodies can be evolved with a learned controller."""
    return tuple(name for name, e in TABLES["task"].items() if e.bodies)


def body_stopper_types() -> tuple[str, ...]:
    """The stoppers that watch a body's learning curve only."""
    return tuple(name for name, e in TABLES["stopper"].items() if e.body)
