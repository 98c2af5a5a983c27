"""Runs as tidy pandas DataFrames: ``gesp_evo.analysis.load(dirs)``.

One row per evaluation (per body, per inner evaluation, per point of a best-so-far curve), with
the run's name, seed and labels (a suite's axes: ``encoding``, ``stopper``, ...) as columns, so
a comparison is a ``groupby``. It reads only the stores, like the rest of the analysis. pandas is
an optional extra: ``pip install "gesp-evo[analysis]"``.

    >>> from gesp_evo.analysis import load
    >>> runs = load(["runs/quickstart"])
    >>> runs.evaluations.groupby(["encoding", "stopper"])["steps"].sum()
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gesp_evo.analysis.runs import find_stores, load_run
from gesp_evo.errors import MissingExtraError
from gesp_evo.experiment.store import Body, InnerEvaluations, Store

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


@dataclass(frozen=True)
class Frames:
    """The tables of one or more runs (empty frames where a run has no such rows)."""

    #: one row per (outer) evaluation: generation, idx, fitness, steps, cum_steps, outcome,
    #: stopped_by, eligible, wall_seconds, error
    evaluations: pd.DataFrame
    #: nested runs: one row per body (its evaluation's columns, its inner evaluation count and
    #: the length and last value of its learning curve)
    bodies: pd.DataFrame
    #: nested runs: every inner evaluation, with its body's generation and idx
    inner: pd.DataFrame
    #: the best eligible fitness after each evaluation (NaN before the first eligible one),
    #: against the run's cumulative simulated steps
    best_so_far: pd.DataFrame
    #: the label columns (a suite's axes, in the order of the first run that has each)
    labels: tuple[str, ...] = ()


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:
        raise MissingExtraError('gesp_evo.analysis.load needs pandas: pip install "gesp-evo[analysis]"'
                        ) from None
    return pandas


def load(dirs: str | Path | list[str | Path]) -> Frames:
    """Every run store (``run.db``) under ``dirs`` as tidy DataFrames (see :class:`Frames`).

    Runs come in path order; within a run, rows keep the store's order. A label that one run
    has and another lacks is NaN for the other.
    """
    pd = _pandas()
    paths = [dirs] if isinstance(dirs, str | Path) else list(dirs)
    parts: dict[str, list[Any]] = {"evaluations": [], "bodies": [], "inner": [], "best_so_far": []}
    labels: dict[str, None] = {}
    for db in find_stores(paths):
        frames, names = _run_frames(pd, db)
        for key, frame in frames.items():
            parts[key].append(frame)
        labels.update(dict.fromkeys(names))
    return Frames(**{k: _concat(pd, v) for k, v in parts.items()}, labels=tuple(labels))


def _concat(pd: Any, frames: list[Any]) -> Any:
    frames = [f for f in frames if len(f)] or frames[:1]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _run_frames(pd: Any, db: Path) -> tuple[dict[str, Any], list[str]]:
    """One run's frames, and the names of its label columns."""
    with Store.open(db) as store:
        meta = store.run_meta()
        ev = store.evaluations()
        bodies = store.bodies()
        inner = store.inner_evaluations() if bodies else None
    labels = {str(k): str(v) for k, v in meta.labels.items()}
    run = {"run": meta.name, "seed": meta.seed, **labels}
    evaluations = _with_run(pd, run, {**ev, "eligible": ev.eligible.astype(bool)})
    best = _with_run(pd, run, {"evaluation": np.arange(len(ev.fitness)),
                               "cum_steps": ev.cum_steps,
                               "best": load_run(db).best_so_far()})
    body_rows, inner_rows = _body_columns(bodies, inner)
    return {"evaluations": evaluations, "best_so_far": best,
            "bodies": _with_run(pd, run, body_rows) if bodies else pd.DataFrame(),
            "inner": _with_run(pd, run, inner_rows) if inner_rows else pd.DataFrame()}, list(labels)


def _body_columns(bodies: list[Body], inner: InnerEvaluations | None
                  ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The bodies' columns (their learning curves as length and last value) and the inner
    evaluations' (each with its body's generation and idx instead of a row id)."""
    body_rows: dict[str, Any] = {k: [getattr(b, k) for b in bodies] for k in (
        "evaluation_id", "generation", "idx", "inner_evaluations", "fitness", "steps",
        "cum_steps", "outcome", "stopped_by", "eligible")}
    curves = [b.learning_curve for b in bodies]
    body_rows["curve_length"] = [0 if c is None else len(c) for c in curves]
    body_rows["curve_end"] = [np.nan if c is None or not len(c) else float(c[-1]) for c in curves]
    if inner is None:
        return body_rows, {}
    where = {b.evaluation_id: (b.generation, b.idx) for b in bodies}
    inner_rows = {"body_generation": [where[i][0] for i in inner.body_id],
                  "body_idx": [where[i][1] for i in inner.body_id],
                  **{k: v for k, v in inner.items() if k != "body_id"}}
    inner_rows["eligible"] = np.asarray(inner.eligible).astype(bool)
    return body_rows, inner_rows


def _with_run(pd: Any, run: dict[str, Any], columns: dict[str, Any]) -> Any:
    frame = pd.DataFrame(columns)
    for i, (key, value) in enumerate(run.items()):
        frame.insert(i, key, value)
    return frame
