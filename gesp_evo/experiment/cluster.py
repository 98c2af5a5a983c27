"""A suite's cells as Ray tasks on a cluster, their stores gathered on the driver.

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
cells write their stores straight there and nothing is shipped.
"""

from __future__ import annotations

import hashlib
import logging
import os
import socket
import sqlite3
import tempfile
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gesp_evo.errors import ConfigError, MissingExtraError
from gesp_evo.experiment.cluster_progress import watch
from gesp_evo.experiment.config import ExperimentConfig
from gesp_evo.experiment.store import DB_NAME

log = logging.getLogger(__name__)

#: How often Ray runs a cell again after its node or worker died, before the suite gives up.
MAX_RETRIES = 3
#: Seconds between two looks at a running cell's store for a new checkpoint.
SHIP_POLL_SECONDS = 0.2
#: Environment variable naming a node's local scratch directory for the stores of its cells.
SCRATCH_ENV = "GESP_EVO_SCRATCH"

Cell = tuple[str, dict[str, str], ExperimentConfig, dict[str, Any]]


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


# -- consistent copies of a store ------------------------------------------------------------
def snapshot(db: Path) -> bytes:
    """The bytes of a consistent copy of the SQLite file ``db`` (live or not): one backup step
    under a read transaction, so the copy holds exactly the committed generations. The copy is
    a single self-contained file (rollback journal mode, no WAL beside it)."""
    with tempfile.TemporaryDirectory(prefix="gesp-evo-ship-") as tmp:
        copy = Path(tmp) / DB_NAME
        src = sqlite3.connect(db)
        dst = sqlite3.connect(copy)
        try:
            src.backup(dst)
            dst.execute("PRAGMA journal_mode=DELETE")
        finally:
            dst.close()
            src.close()
        return copy.read_bytes()


def _checkpoint_generation(db: Path) -> int | None:
    """The generation of the store's checkpoint (None: no store or no checkpoint yet)."""
    if not db.is_file():
        return None
    conn = sqlite3.connect(db)
    try:
        row = conn.execute("SELECT max(generation) FROM checkpoints").fetchone()
    except sqlite3.OperationalError:  # created, tables not yet there
        return None
    finally:
        conn.close()
    return None if row is None or row[0] is None else int(row[0])


def place(path: Path, data: bytes) -> None:
    """Put ``data`` at ``path`` atomically (a reader sees the old file or the new one), first
    removing a stale WAL beside it that SQLite would otherwise replay onto the new file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(path.name + ".part")
    part.write_bytes(data)
    for side in ("-wal", "-shm"):
        path.with_name(path.name + side).unlink(missing_ok=True)
    os.replace(part, path)


class _Shipper:
    """Watches a running cell's store and sends a snapshot after every new checkpoint."""

    def __init__(self, db: Path, send: Callable[[bytes], None]) -> None:
        self._db, self._send = db, send
        self._stop = threading.Event()
        self._last: int | None = None
        self._thread = threading.Thread(target=self._watch, name="gesp-evo-shipper", daemon=True)

    def __enter__(self) -> _Shipper:
        self._thread.start()
        return self

    def _watch(self) -> None:
        while not self._stop.wait(SHIP_POLL_SECONDS):
            try:
                gen = _checkpoint_generation(self._db)
                if gen is not None and gen != self._last:
                    self._send(snapshot(self._db))
                    self._last = gen
            except sqlite3.Error as exc:  # a passing lock: the next look ships it
                log.warning("could not copy %s: %s", self._db, exc)

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        if self._db.is_file():  # the end (done, or as far as it got): always shipped
            self._send(snapshot(self._db))


# -- the driver-side actor -------------------------------------------------------------------
class Gatherer:
    """Lives on the driver's node (a Ray actor): hands a starting cell its shipped store,
    writes every snapshot a cell ships into the suite directory, and keeps the progress."""

    def __init__(self, out: str) -> None:
        self.out = Path(out)
        self.running: dict[str, str] = {}
        self.done: dict[str, str] = {}
        self.events: list[str] = []
        self.attempts: dict[str, int] = {}

    def begin(self, cell: str, node: str, ship: bool) -> tuple[int, bytes | None]:
        """A cell starts on ``node``: (its attempt number, the store it continues from, None
        for a fresh one)."""
        self.running[cell] = node
        self.attempts[cell] = attempt = self.attempts.get(cell, 0) + 1
        db = self.out / cell / DB_NAME
        gen = _checkpoint_generation(db)
        if attempt > 1 or gen is not None:
            where = "from the start" if gen is None else f"after generation {gen}"
            what = "rescheduled" if attempt > 1 else "resumed"
            self.events.append(f"{cell}: {what} on node {node[:8]}, {where}")
        if not ship or not db.is_file():
            return attempt, None
        return attempt, snapshot(db)

    def ship(self, cell: str, attempt: int, data: bytes) -> None:
        """Keep a snapshot, unless an attempt Ray has since replaced sent it (a node it
        declared dead may still be running for a while)."""
        if attempt == self.attempts[cell]:
            place(self.out / cell / DB_NAME, data)

    def end(self, cell: str, attempt: int) -> None:
        if attempt == self.attempts[cell]:
            self.done[cell] = self.running.pop(cell)

    def state(self) -> tuple[dict[str, str], dict[str, str], list[str]]:
        """(running cell -> node id, finished cell -> node id, every event so far)."""
        return dict(self.running), dict(self.done), list(self.events)


def scratch_dir(node: str, out: Path) -> Path:
    """This node's directory for a suite's cells: under ``$GESP_EVO_SCRATCH`` (else the system
    temporary directory), keyed by node (nodes may share a disk) and by suite directory."""
    root = Path(os.environ.get(SCRATCH_ENV) or tempfile.gettempdir()) / "gesp-evo-cells"
    return root / node[:16] / hashlib.sha1(str(out).encode()).hexdigest()[:12]


def run_cell_task(name: str, raw: dict[str, Any], labels: dict[str, str], out: str,
                  shared: bool, gatherer: Any) -> tuple[str, str]:
    """One cell on whatever node Ray chose (the body of the Ray task)."""
    import shutil

    import ray

    from gesp_evo.experiment.suite import run_cell

    node = ray.get_runtime_context().get_node_id()
    attempt, start = ray.get(gatherer.begin.remote(name, node, not shared))
    if shared:
        result = run_cell(name, raw, labels, str(Path(out) / name), False)
    else:
        local = scratch_dir(node, Path(out)) / name
        shutil.rmtree(local, ignore_errors=True)
        local.mkdir(parents=True)
        if start is not None:
            (local / DB_NAME).write_bytes(start)
        with _Shipper(local / DB_NAME,
                      lambda b: ray.get(gatherer.ship.remote(name, attempt, b))):
            result = run_cell(name, raw, labels, str(local), False)
        shutil.rmtree(local, ignore_errors=True)
    ray.get(gatherer.end.remote(name, attempt))
    return result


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


def check_writable(directory: Path) -> None:
    """A shared suite directory must be creatable and writable from here."""
    probe = directory / ".gesp-evo-write-test"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"--shared-dir {directory}: not writable "
                        f"({exc.strerror or exc})") from None


def run_on_cluster(suite_name: str, cells: Sequence[Cell], out: Path, options: ClusterOptions,
                   progress: bool) -> None:
    """Run every unfinished cell of ``cells`` as a Ray task; stores end up under ``out``."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    from gesp_evo.experiment.suite import cell_status

    ray = _import_ray()
    out = out.resolve()
    if options.shared:
        check_writable(out)
    connected = connect(ray, options.address)
    try:
        check_cpus(ray, cells, options.address)
        todo = [c for c in cells if cell_status(out / c[0]) != "done"]
        here = ray.get_runtime_context().get_node_id()
        gatherer = ray.remote(Gatherer).options(
            num_cpus=0, scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=False),
        ).remote(str(out))
        task = ray.remote(run_cell_task)
        refs = {task.options(num_cpus=cell_cpus(cfg), max_retries=MAX_RETRIES,
                             retry_exceptions=False, name=f"gesp-evo {name}")
                .remote(name, raw, labels, str(out), options.shared, gatherer): name
                for name, labels, cfg, raw in todo}
        watch(ray, refs, gatherer, suite_name, len(cells), len(cells) - len(todo), progress)
    finally:
        if connected:
            ray.shutdown()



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
