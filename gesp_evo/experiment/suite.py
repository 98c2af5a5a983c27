"""Run every cell of a suite (a grid of experiments), then report.

With ``jobs > 1`` cells run in separate spawned processes, with ``jobs=1`` in this one; each cell
uses the executor its own config names (so keep ``jobs x workers`` within the cores). A cell whose
store says ``done`` is skipped and an interrupted one is resumed, so re-running a suite after a
failure loses nothing. The process running a suite holds the directory's writer claim
(``gesp_evo.experiment.writer``): a second ``compare`` on it refuses in one line.

With ``cluster`` (``gesp-evo compare --ray ADDRESS``) every cell is a Ray task on a cluster and
the stores are gathered here (``gesp_evo.experiment.cluster``); the directory ends the same.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gesp_evo.errors import ConfigError
from gesp_evo.experiment.cells import Cell, run_cell
from gesp_evo.experiment.config import expand_suite, load_suite
from gesp_evo.experiment.writer import claim_directory

if TYPE_CHECKING:
    from gesp_evo.experiment.cluster import ClusterOptions

log = logging.getLogger(__name__)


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
    if cluster is not None and jobs != 1:
        raise ConfigError("--jobs runs cells as local processes; with --ray the cluster runs as "
                          "many at once as its CPUs hold: drop --jobs")
    if cluster is not None:  # it claims the directory once it has joined the cluster
        from gesp_evo.experiment.cluster import run_on_cluster

        run_on_cluster(suite.name, cells, out, cluster, progress)
    else:
        with claim_directory(out):
            _run_here(suite.name, cells, out, jobs, progress)
    return [str(out / name) for name, *_ in cells]


def _run_here(suite_name: str, cells: Sequence[Cell], out: Path, jobs: int,
              progress: bool) -> None:
    """The cells on this machine: one after the other here, or in ``jobs`` processes."""
    if jobs == 1:
        for name, labels, _cfg, raw in cells:
            _, msg = run_cell(name, raw, labels, str(out / name), progress)
            log.info("%s: %s", name, msg)
        return
    from rich.progress import Progress

    ctx = mp.get_context("spawn")
    with Progress(disable=not progress) as bar, ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        task = bar.add_task(f"{suite_name}: {len(cells)} runs", total=len(cells))
        futures = [pool.submit(run_cell, name, raw, labels, str(out / name), False)
                   for name, labels, _cfg, raw in cells]
        for fut in as_completed(futures):
            name, msg = fut.result()
            bar.console.print(f"{name}: {msg}") if progress else log.info("%s: %s", name, msg)
            bar.advance(task)
