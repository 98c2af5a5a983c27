"""A suite's cells as Ray tasks on a cluster, their stores gathered on the driver: the driver's
side (joining the cluster, the checks before any cell, submitting and resubmitting the cells).

Every cell is one Ray task asking for the CPUs its own config uses (``cell_cpus``); Ray decides
where and when it runs, and re-runs it elsewhere when its node is lost (``max_retries``). The
cell writes its store on the local disk of the node it runs on (``$GESP_EVO_SCRATCH``, else the
system's temporary directory). A thread beside the run watches the store: after every new
checkpoint, and once more at the end, it takes a consistent copy (SQLite's backup API, never a
file copy of a live WAL database) and ships it to the gatherer, an actor pinned to the driver's
node, which puts it at ``<suite dir>/<cell>/run.db`` atomically. The driver so ends with exactly
the directories a local ``compare`` writes, and ``report`` reads them unchanged.

A cell (re)starting anywhere starts from what the driver holds: a finished store is not even
submitted, an unfinished one is copied to the node and resumed from its last checkpoint, so a
rescheduled cell (lost node) and a rerun suite (killed driver) continue where the last shipped
checkpoint left them, and the project's determinism makes their final stores those of an
uninterrupted run. With ``shared=True`` the suite directory is on a filesystem every node sees:
cells write their stores straight there and nothing is shipped; each node first checks that
the directory it sees is the driver's (it holds the driver's writer claim), and a node that
cannot use it fails the cell in one line, which the driver then submits to another node.

One writer per cell: the gatherer numbers the attempts at each cell (the fencing token, which
``gesp_evo.experiment.writer.attempt`` puts into the store's writer claim). A node Ray declared
dead may still run its attempt; the newer attempt takes the store over, the older one finds out
at its next write, or when the driver refuses its snapshot (stale, or not a store of the schema:
``store_check``), and stops writing. docs/cluster.md says what is guaranteed.

The node's side is ``cluster_node`` (the task, the shipper, the fence), the copies and the
gatherer ``cluster_stores``, the display ``cluster_progress``.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gesp_evo.errors import ClusterError, ConfigError, MissingExtraError
from gesp_evo.experiment.cells import Cell, cell_status
from gesp_evo.experiment.cluster_node import check_writable, run_cell_task
from gesp_evo.experiment.cluster_progress import watch
from gesp_evo.experiment.cluster_stores import Gatherer
from gesp_evo.experiment.config import ExperimentConfig
from gesp_evo.experiment.writer import claim_directory

log = logging.getLogger(__name__)

#: How often Ray runs a cell again after its node or worker died, before the suite gives up.
MAX_RETRIES = 3


@dataclass(frozen=True)
class ClusterOptions:
    """Where the cells run: ``address`` is a Ray address (``auto`` or ``HOST:PORT`` of a
    cluster this machine is a node of; a process already connected to Ray uses that connection
    as it is); ``shared`` says the suite directory is on a filesystem every node sees (stores
    are written straight there, nothing is shipped)."""

    address: str
    shared: bool = False


def cell_cpus(cfg: ExperimentConfig) -> int:
    """The CPUs a cell's run keeps busy: its process pool's workers, one for a serial run.
    A cell whose own executor is Ray asks for none: its evaluations are Ray tasks that each
    ask for their own CPU on the same cluster."""
    ex = cfg.executor
    if ex.type == "ray":
        return 0
    return ex.workers if ex.type == "process" else 1


# -- the driver ------------------------------------------------------------------------------
def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise MissingExtraError("--ray needs the ray extra: pip install 'gesp-evo[ray]'") from None
    return ray


def _reachable(address: str) -> None:
    """Fail fast (seconds, not Ray's minute of retries) when nothing listens at HOST:PORT."""
    if address.startswith("ray://"):  # the gatherer would write on the head, not here
        raise ConfigError(f"--ray {address}: Ray Client addresses are not supported; run compare "
                        "on a node of the cluster with --ray auto or --ray HOST:PORT")
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise ConfigError(f"--ray {address}: not a Ray address (auto or HOST:PORT)")
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as exc:
        raise ConfigError(f"--ray {address}: no Ray cluster answers there "
                        f"({exc.strerror or exc})") from None


def connect(ray: Any, address: str) -> bool:
    """Join the cluster at ``address``; True when this call connected (and must disconnect).

    A process already connected to Ray (a library caller's own ``ray.init``) keeps that
    connection, but only when it is the cluster asked for: the address is checked first either
    way, and a connection to another instance is refused rather than silently used."""
    if address != "auto":
        _reachable(address)
    if ray.is_initialized():
        current = ray.get_runtime_context().gcs_address
        if address not in ("auto", current):
            raise ConfigError(f"--ray {address}: this process is already connected to the Ray "
                              f"instance at {current}; disconnect it (ray.shutdown()) first")
        return False
    try:
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING,
                 namespace="gesp-evo")
    except (ConnectionError, RuntimeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        hint = " (start one with 'ray start --head')" if address == "auto" else ""
        raise ConfigError(f"--ray {address}: cannot join a Ray cluster{hint}: {first}") from None
    return True


def check_cpus(ray: Any, cells: Sequence[Cell], address: str) -> None:
    """Every cell must fit on one node of the cluster as it is now."""
    alive = [n for n in ray.nodes() if n.get("Alive")]
    largest = max((n["Resources"].get("CPU", 0.0) for n in alive), default=0.0)
    for name, _, cfg, _ in cells:
        need = cell_cpus(cfg)
        if need > largest:
            raise ConfigError(f"{name}: executor.workers = {need} asks for {need} CPUs on one node, "
                            f"but the largest node of the Ray cluster at {address} has "
                            f"{largest:g}")


def _other_node(ray: Any, need: int, avoid: set[str], placed: dict[str, int]) -> str:
    """A live node outside ``avoid`` with ``need`` CPUs, the one given fewest cells so far."""
    nodes = sorted(n["NodeID"] for n in ray.nodes() if n.get("Alive")
                   and n["NodeID"] not in avoid and n["Resources"].get("CPU", 0.0) >= need)
    if not nodes:
        raise ClusterError(f"no live node with {need} CPUs can use the shared directory "
                           f"({len(avoid)} nodes cannot)")
    node = min(nodes, key=lambda n: placed.get(n, 0))
    placed[node] = placed.get(node, 0) + 1
    return node


def run_on_cluster(suite_name: str, cells: Sequence[Cell], out: Path, options: ClusterOptions,
                   progress: bool) -> None:
    """Run every unfinished cell of ``cells`` as a Ray task; stores end up under ``out``.

    This process holds the writer claim on ``out`` while the cells run (``claim_directory``):
    a second driver is refused, and a node checks, before its first cell, that the shared
    directory it sees holds that claim."""
    ray = _import_ray()
    out = out.resolve()
    if options.shared:
        check_writable(out)
    connected = connect(ray, options.address)
    try:
        check_cpus(ray, cells, options.address)
        with claim_directory(out):
            _run_cells(ray, suite_name, cells, out, options.shared, progress)
    finally:
        if connected:
            ray.shutdown()


def _run_cells(ray: Any, suite_name: str, cells: Sequence[Cell], out: Path, shared: bool,
               progress: bool) -> None:
    """Submit every unfinished cell and watch them to the end (the directory is claimed)."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    todo = {c[0]: c for c in cells if cell_status(out / c[0]) != "done"}
    here = ray.get_runtime_context().get_node_id()
    gatherer = ray.remote(Gatherer).options(
        num_cpus=0, scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=False),
    ).remote(str(out))
    task = ray.remote(run_cell_task)
    driver = (socket.gethostname(), os.getpid())
    avoid: set[str] = set()  # nodes that cannot use the shared directory
    placed: dict[str, int] = {}

    def submit(name: str, bad_node: str | None = None) -> Any:
        _, labels, cfg, raw = todo[name]
        opts: dict[str, Any] = {}
        if bad_node is not None:
            avoid.add(bad_node)
            opts["scheduling_strategy"] = NodeAffinitySchedulingStrategy(
                _other_node(ray, cell_cpus(cfg), avoid, placed), soft=False)
        return task.options(num_cpus=cell_cpus(cfg), max_retries=MAX_RETRIES,
                            retry_exceptions=False, name=f"gesp-evo {name}", **opts
                            ).remote(name, raw, labels, str(out), shared, gatherer,
                                     driver)

    watch(ray, {submit(name): name for name in todo}, gatherer, suite_name, len(cells),
          len(cells) - len(todo), progress, retries=MAX_RETRIES, resubmit=submit)
    unfinished = [name for name in todo if cell_status(out / name) != "done"]
    if unfinished:
        raise ClusterError(f"{len(unfinished)} cells did not finish ({', '.join(unfinished)}); "
                           "the same command again resumes them")


def cli_options(ray: str | None, shared_dir: str | None, out: str | None,
                suite: Path) -> tuple[ClusterOptions | None, Path]:
    """``compare``'s ``--ray``/``--shared-dir``/``--out`` as (cluster options, suite dir)."""
    if shared_dir is not None:
        if ray is None:
            raise ConfigError("--shared-dir needs --ray ADDRESS (it names where cluster nodes "
                            "write their stores)")
        if out is not None and Path(out).resolve() != Path(shared_dir).resolve():
            raise ConfigError("--shared-dir is the suite directory: give it or --out, not both")
        return ClusterOptions(ray, shared=True), Path(shared_dir)
    folder = Path(out) if out else Path("runs") / suite.stem
    return (None if ray is None else ClusterOptions(ray)), folder
