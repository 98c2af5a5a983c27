"""Run every cell of a suite (a grid of experiments), then report.

With ``jobs > 1`` cells run in separate spawned processes, with ``jobs=1`` in this one; each cell
uses the executor its own config names (so keep ``jobs x workers`` within the cores). A cell whose
store says ``done`` is skipped and an interrupted one is resumed, so re-running a suite after a
failure loses nothing.

With ``cluster`` (``gesp-evo compare --ray ADDRESS``) every cell is a Ray task on a cluster and
the stores are gathered here (``gesp_evo.experiment.cluster``); the directory ends the same.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gesp_evo.errors import ConfigError
from gesp_evo.experiment.config import expand_suite, load_suite, validate_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import DB_NAME, Store

if TYPE_CHECKING:
    from gesp_evo.experiment.cluster import ClusterOptions

log = logging.getLogger(__name__)


def cell_status(out: Path) -> str | None:
    """A cell directory's store status (``done``, ``running``, ...), None when it has none."""
    db = out / DB_NAME
    if not db.is_file():
        return None
    with Store.open(db) as store:
        return store.meta().get("status")


def run_cell(name: str, raw: dict[str, Any], labels: dict[str, str], out: str,
             progress: bool) -> tuple[str, str]:
    """Run, resume or skip one cell into ``out``; returns (name, one-line summary)."""
    cfg = validate_experiment(raw, name)
    status = cell_status(Path(out))
    if status == "done":
        return name, "skipped (done)"
    has_checkpoint = False
    if status is not None:
        with Store.open(Path(out)) as store:
            has_checkpoint = store.last_checkpoint() is not None
        if not has_checkpoint:
            (Path(out) / DB_NAME).unlink()
    summary = run_experiment(cfg, raw, out, labels=labels, progress=progress,
                             resume=has_checkpoint)
    return name, f"{summary.evaluations} evaluations, {summary.steps} steps, best {summary.best_fitness}"


def run_suite(path: str | Path, out_dir: str | Path, *, jobs: int = 1,
              overrides: dict[str, Any] | None = None, progress: bool = True,
              cluster: ClusterOptions | None = None) -> list[str]:
    """Run all cells of the suite at ``path`` into ``out_dir/<cell>/``.

    Args:
        path: the suite YAML (a base experiment and a grid of axes and seeds).
        out_dir: where each cell's run directory is created.
        jobs: cells run at once, each in its own process (1: one after the other, here).
        overrides: ``--set``-style dotted keys applied to every cell.
        progress: show progress (a bar per run with ``jobs=1``, a bar over the runs otherwise).
        cluster: run the cells as Ray tasks on that cluster instead of ``jobs`` local
            processes (docs/cluster.md); every store ends in ``out_dir`` all the same.

    Returns:
        The cells' run directories, in grid order.

    Raises:
        ConfigError: the suite, its base experiment or one of its cells is invalid (every cell
            is validated before any runs), ``jobs < 1``, or the cluster options are unusable
            (an unreachable address, an unwritable shared directory, a cell larger than any
            node).
    """
    suite, base = load_suite(path)
    if overrides:
        suite = suite.model_copy(update={"set": {**suite.set, **overrides}})
    cells = expand_suite(suite, base, str(path))
    out = Path(out_dir)
    if jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {jobs}")
    dirs = [str(out / name) for name, *_ in cells]
    if cluster is not None:
        if jobs != 1:
            raise ConfigError("--jobs runs cells as local processes; with --ray the cluster runs as "
                            "many at once as its CPUs hold: drop --jobs")
        from gesp_evo.experiment.cluster import run_on_cluster

        run_on_cluster(suite.name, cells, out, cluster, progress)
        return dirs
    if jobs == 1:
        for (name, labels, _cfg, raw), d in zip(cells, dirs, strict=True):
            _, msg = run_cell(name, raw, labels, d, progress)
            log.info("%s: %s", name, msg)
        return dirs
    from rich.progress import Progress

    ctx = mp.get_context("spawn")
    with Progress(disable=not progress) as bar, ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        task = bar.add_task(f"{suite.name}: {len(cells)} runs", total=len(cells))
        futures = [pool.submit(run_cell, name, raw, labels, d, False)
                   for (name, labels, _cfg, raw), d in zip(cells, dirs, strict=True)]
        for fut in as_completed(futures):
            name, msg = fut.result()
            bar.console.print(f"{name}: {msg}") if progress else log.info("%s: %s", name, msg)
            bar.advance(task)
    return dirs
