"""The store's typed, frozen records: what a reader gets back (run meta, evaluations, bodies).

Each record names its fields, so a reader learns the columns from the type, not from the SQL.
Rows are frozen dataclasses; the column tables (``Evaluations``, ``InnerEvaluations``) hold one
numpy array per column, in row order. Every record also reads by key (``body["fitness"]``, a
``Mapping``), as the dicts the store returned before did; the package's own code reads fields.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np


class _ByKey(Mapping[str, Any]):
    """Key access to a dataclass's fields (``record["name"]`` is ``record.name``)."""

    def __getitem__(self, key: str) -> Any:
        if key not in self._names():
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def _names(self) -> tuple[str, ...]:
        return tuple(f.name for f in fields(self))  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class RunMeta(_ByKey):
    """What a reader may rely on of a run's metadata (``Store.run_meta``); ``entries`` holds
    every entry as stored, these fields included."""

    name: str
    seed: int
    direction: str
    #: ``running``, ``done``, ``interrupted``, ... (``?`` when the store never said)
    status: str
    #: control steps of one evaluation (0 when the store does not say)
    t_max: int
    #: the run's step budget (None: none)
    budget_steps: int | None
    #: the run's labels as written (a suite's cell: encoding, stopper, ...)
    labels: dict[str, Any]
    #: the resolved config, and the config as written
    config: dict[str, Any]
    raw_config: dict[str, Any]
    #: a nested run (bodies learned by an inner run), a shadow run (every whole curve kept)
    nested: bool
    shadow: bool
    #: steps simulated beyond the budget's by speculative parallel runs
    speculative_steps: int
    entries: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_entries(cls, entries: Mapping[str, Any], default_name: str) -> RunMeta:
        """The record of a store's ``meta`` entries (missing ones get the defaults above)."""
        return cls(
            name=str(entries.get("name", default_name)), seed=int(entries.get("seed", 0)),
            direction=str(entries.get("direction", "maximize")),
            status=str(entries.get("status", "?")), t_max=int(entries.get("t_max", 0) or 0),
            budget_steps=entries.get("budget_steps"),
            labels=dict(entries.get("labels") or {}),
            config=dict(entries.get("config") or {}),
            raw_config=dict(entries.get("raw_config") or {}),
            nested=bool(entries.get("nested")), shadow=bool(entries.get("shadow")),
            speculative_steps=int((entries.get("speculation") or {}).get("speculative_steps", 0)),
            entries=dict(entries),
        )


@dataclass(frozen=True, eq=False)
class Evaluations(_ByKey):
    """The evaluations table as columns, one entry per evaluation in the order written."""

    generation: np.ndarray
    idx: np.ndarray
    fitness: np.ndarray
    steps: np.ndarray
    #: simulated steps of the run up to and including this evaluation
    cum_steps: np.ndarray
    outcome: np.ndarray
    stopped_by: np.ndarray
    #: 0/1 as stored (``.astype(bool)`` for a mask)
    eligible: np.ndarray
    wall_seconds: np.ndarray
    #: what a failed evaluation raised (None for the others)
    error: np.ndarray


@dataclass(frozen=True, eq=False)
class InnerEvaluations(_ByKey):
    """A nested run's inner evaluations as columns, each linked to its body's evaluation id."""

    body_id: np.ndarray
    inner_generation: np.ndarray
    idx: np.ndarray
    fitness: np.ndarray
    steps: np.ndarray
    outcome: np.ndarray
    stopped_by: np.ndarray
    eligible: np.ndarray


@dataclass(frozen=True, eq=False)
class Body(_ByKey):
    """One body of a nested run, with its row of the evaluations table."""

    evaluation_id: int
    generation: int
    idx: int
    inner_evaluations: int
    #: the body's genome (JSON) and its learned controller (None: none learned)
    genome: Any
    controller: Any
    #: best eligible inner fitness after each inner evaluation (float64, what the body
    #: stopper compared; None: none kept)
    learning_curve: np.ndarray | None
    fitness: float
    steps: int
    cum_steps: int
    outcome: str
    stopped_by: str | None
    eligible: bool


@dataclass(frozen=True, eq=False)
class Audit(_ByKey):
    """A halted body learned on in shadow by the false-stop audit."""

    generation: int
    idx: int
    #: the inner evaluations the body had when it was halted, and its fitness then
    halted_at: int
    halted_fitness: float | None
    #: the best body fitness known at the halt (None: none yet)
    best_known: float | None
    #: the shadow learning's result, its steps (outside the budget) and its curve
    fitness: float | None
    steps: int
    inner_evaluations: int
    outcome: str
    learning_curve: np.ndarray | None


@dataclass(frozen=True, eq=False)
class InnerAudit(_ByKey):
    """A stopped inner evaluation run again from its seed without the stopper, to ``t_max``,
    by the inner false-stop audit (outside the budget and outside evolution)."""

    #: the body ``(generation, idx)``, the evaluation's 1-based index in the body's inner run
    #: (submission order) and its inner ``(generation, idx)``
    generation: int
    idx: int
    evaluation: int
    inner_generation: int
    inner_idx: int
    #: the stopper that cut it short, the step it was cut at and its fitness then
    stopped_by: str | None
    halted_at: int
    halted_fitness: float | None
    #: the best usable inner fitness of that body the stopper knew when it cut the evaluation
    #: (for GESP, its reference's final value; None: none yet)
    best_known: float | None
    #: the finished evaluation's fitness and steps (outside the budget) and outcome
    fitness: float | None
    steps: int
    outcome: str
    #: the value of the stopper's knob it was cut under (gesp: t_grace in steps; percentile:
    #: q; rungs: eta; no_gain: ratio; None: a stopper without one)
    setting: float | None


@dataclass(frozen=True, eq=False)
class RiskSetting(_ByKey):
    """The knob setting one level's stopper had in one outer generation under a risk budget."""

    generation: int
    #: ``inner`` (the inner evaluations' stopper) or ``body`` (the body stopper)
    level: str
    knob: str
    setting: float
    #: the audits at this setting, and their false stops, when the controller chose it
    audits: int
    false_stops: int


@dataclass(frozen=True, eq=False)
class Retrained(_ByKey):
    """One of the best bodies learned again by the two-phase retraining."""

    rank: int
    evaluation_id: int
    #: the body's fitness in phase 1 and after the retraining
    first_fitness: float
    fitness: float
    steps: int
    inner_evaluations: int


@dataclass(frozen=True, eq=False)
class Reevaluation(_ByKey):
    """A no-stopping re-evaluation (of a generation's best, or of the final best)."""

    generation: int
    #: ``generation_best`` or ``final``
    kind: str
    episode: int
    fitness: float
    steps: int
    outcome: str
