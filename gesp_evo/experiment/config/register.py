"""Registering from outside the package: stoppers, learners, tasks (worlds) and genomes.

``register_stopper("plateau", Plateau)`` is all a stopping rule of one's own needs to be named
in a config (``stopper: {type: plateau, patience: 400}``), as the inner or as the body stopper:
its config fields come from ``Plateau.__init__`` (``gesp_evo.experiment.config.derive``) unless
a model is given, and the platform fills ``direction`` and ``t_max`` where the constructor takes
them. A learner is registered the same way (the platform fills ``n_params``, ``rng``,
``direction``, ``genome_factory`` and ``x0``); a task with its config model and its problem
class; a genome class by its ``kind``. The shipped kinds are registered with these very calls.
"""

from __future__ import annotations

import inspect
import sys
from collections.abc import Callable
from typing import Any

from pydantic import BaseModel

from gesp_evo.errors import ConfigError
from gesp_evo.experiment.config.derive import derive_model
from gesp_evo.experiment.config.registered import Entry, add, load
from gesp_evo.experiment.config.stopper_base import StopperModel
from gesp_evo.stopping import Stopper

#: constructor parameters of a stopper the platform fills (never config fields)
STOPPER_PLATFORM = ("direction", "t_max")
#: constructor parameters of a learner the platform fills (never config fields)
LEARNER_PLATFORM = ("n_params", "rng", "direction", "genome_factory", "x0")


def register_stopper(name: str, cls: type[Stopper] | str, *,
                     model: type[BaseModel] | None = None, body: bool = False
                     ) -> type[BaseModel]:
    """Make ``stopper: {type: name, ...}`` (and ``nested.body_stopper``) build ``cls``.

    Args:
        name: the ``type`` tag a config names it by.
        cls: a ``gesp_evo.stopping.Stopper`` subclass, or ``"module:Class"`` (with ``model``).
        model: its config model, a :class:`StopperModel` (None: derived from the
            constructor's annotated parameters).
        body: it watches a body's learning curve only (refused as an evaluation's stopper).

    Returns:
        The config model (given or derived).

    Raises:
        ConfigError: ``cls`` is not a stopper class, or ``name`` is taken.
    """
    if model is None:
        target = _class(cls, "stopper")
        if not issubclass(target, Stopper):
            raise ConfigError(f"register_stopper: {target.__qualname__} is not a "
                              "gesp_evo.stopping.Stopper")
        model = derive_model(name, target, STOPPER_PLATFORM, "stopper", base=StopperModel,
                             origin=_caller())
    elif not issubclass(model, StopperModel):
        raise ConfigError(f"register_stopper: {model.__name__} must derive from "
                          "gesp_evo.experiment.config.StopperModel")
    add("stopper", Entry(name, model, cls, body=body))
    return model


def register_learner(name: str, cls: type | str, *, model: type[BaseModel] | None = None,
                     build: Callable[..., Any] | str | None = None,
                     genomes: bool | None = None) -> type[BaseModel]:
    """Make ``learner: {type: name, ...}`` (and ``nested.learner``) build ``cls``.

    Args:
        name: the ``type`` tag a config names it by.
        cls: the learner class (meeting ``gesp_evo.evolvers.base.AskTellLearner``), or
            ``"module:Class"`` (with ``model``).
        model: its config model (None: derived from the constructor's parameters).
        build: ``(cfg, n_params, rng, direction, genome_factory, x0) -> learner``, or
            ``"module:function"`` (None: the constructor called with the config's fields and
            whichever of ``n_params``, ``rng``, ``direction``, ``genome_factory`` and ``x0``
            it takes).
        genomes: its candidates are genomes of any registered encoding, so it can evolve
            bodies (None: whether the constructor takes ``genome_factory``).

    Returns:
        The config model (given or derived).
    """
    if model is None or genomes is None:
        target = _class(cls, "learner") if model is None or not isinstance(cls, str) else None
        if model is None:
            model = derive_model(name, target, LEARNER_PLATFORM, "learner",  # type: ignore[arg-type]
                                 origin=_caller())
        if genomes is None:
            genomes = target is not None and "genome_factory" in _parameters(target)
    add("learner", Entry(name, model, cls, build=build, genomes=genomes))
    return model


def register_task(name: str, model: type[BaseModel], problem: type | str, *,
                  bodies: bool = False) -> None:
    """Make ``task: {type: name, ...}`` evaluate on ``problem``.

    Args:
        name: the ``type`` tag a config names it by.
        model: the task's config model (``type: Literal[name]``, ``t_max`` and its fields).
        problem: a ``gesp_evo.experiment.problems.Problem`` subclass built as
            ``problem(task_cfg, direction)``, or ``"module:Class"`` (imported on first use,
            so a world's simulator loads only when a run needs it).
        bodies: its bodies can be evolved with a learned controller (nested runs).
    """
    if "t_max" not in model.model_fields:
        raise ConfigError(f"register_task: {model.__name__} needs a t_max field (the longest "
                          "evaluation, every stopper's horizon)")
    add("task", Entry(name, model, problem, bodies=bodies))


def register_genome(cls: type, kind: str | None = None) -> None:
    """Make genome ``kind`` (default ``cls.kind``) a registered encoding: ``task.genome.type``
    names it, and stored genomes of it are rebuilt (``gesp_evo.encodings.genome_from_dict``)."""
    from gesp_evo.encodings import GENOMES

    kind = kind or getattr(cls, "kind", None)
    if not isinstance(kind, str) or not kind:
        raise ConfigError(f"register_genome: {cls.__qualname__} has no kind (give kind=...)")
    old = GENOMES.get(kind)
    if old is not None and old is not cls:
        raise ConfigError(f"register_genome: genome kind {kind!r} is already registered "
                          f"({old.__module__}:{old.__qualname__})")
    GENOMES[kind] = cls


def _caller() -> str | None:
    """The module that called ``register_*`` (two frames up): what a worker imports."""
    name = sys._getframe(2).f_globals.get("__name__")
    return name if isinstance(name, str) else None


def _class(cls: Any, kind: str) -> type:
    target = load(cls)
    if not inspect.isclass(target):
        raise ConfigError(f"register_{kind}: {cls!r} is not a class")
    return target


def _parameters(cls: type) -> set[str]:
    return set(inspect.signature(cls.__init__).parameters)  # type: ignore[misc]
