"""One cell of a suite: run it, resume it or skip it, wherever it runs (here, in a local process,
or as a Ray task on a cluster node)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gesp_evo.experiment.config import ExperimentConfig, validate_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import DB_NAME, Store

#: A suite cell: (run name, variant labels, validated config, raw config).
Cell = tuple[str, dict[str, str], ExperimentConfig, dict[str, Any]]


def cell_status(out: Path) -> str | None:
    """A cell directory's store status (``done``, ``running``, ...), None when it has none."""
    db = out / DB_NAME
    if not db.is_file():
        return None
    with Store.open(db) as store:
        return store.meta().get("status")


def run_cell(name: str, raw: dict[str, Any], labels: dict[str, str], out: str,
             progress: bool) -> tuple[str, str]:
    """Run, resume or skip one cell into ``out``; returns (name, one-line summary).

    A started cell is resumed in its own store (from the start when it has no checkpoint yet),
    never deleted and begun anew: its writer claim is what tells a live writer (refused, one
    line) from a dead one (taken over)."""
    cfg = validate_experiment(raw, name)
    status = cell_status(Path(out))
    if status == "done":
        return name, "skipped (done)"
    summary = run_experiment(cfg, raw, out, labels=labels, progress=progress,
                             resume=status is not None)
    return name, f"{summary.evaluations} evaluations, {summary.steps} steps, best {summary.best_fitness}"
