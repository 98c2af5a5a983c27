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
cells write their stores straight there and nothing is shipped; each node first checks that
the directory it sees is the driver's (it holds the driver's writer claim), and a node that
cannot use it fails the cell in one line, which the driver then submits to another node.

One writer per cell: the gatherer numbers the attempts at each cell (the fencing token, which
``gesp_evo.experiment.writer.attempt`` puts into the store's writer claim). A node Ray declared
dead may still run its attempt; the newer attempt takes the store over, the older one finds out
at its next write, or when the driver refuses its snapshot (stale, or not a store of the schema:
``store_check``), and stops writing. docs/cluster.md says what is guaranteed.
"""

from __future__ import annotations

import contextlib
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

from gesp_evo.errors import (
    ClusterError,
    ConfigError,
    GespEvoError,
    MissingExtraError,
    StaleAttemptError,
    StoreError,
)
from gesp_evo.experiment.cells import Cell, cell_status, run_cell
from gesp_evo.experiment.cluster_progress import CellEnd, watch
from gesp_evo.experiment.config import ExperimentConfig
from gesp_evo.experiment.store import DB_NAME
from gesp_evo.experiment.store_check import check_store_file
from gesp_evo.experiment.writer import (
    SUITE_CLAIM_FILE,
    attempt,
    claim_directory,
    read_claim,
    strip_claim,
)

log = logging.getLogger(__name__)

#: How often Ray runs a cell again after its node or worker died, before the suite gives up.
MAX_RETRIES = 3
#: Seconds between two looks at a running cell's store for a new checkpoint.
SHIP_POLL_SECONDS = 0.2
#: Environment variable naming a node's local scratch directory for the stores of its cells.
SCRATCH_ENV = "GESP_EVO_SCRATCH"
#: Seconds between two questions of a running cell to the driver: is its attempt still current?
FENCE_POLL_SECONDS = 2.0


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


@dataclass(frozen=True)
class Refusal:
    """Why the driver did not keep a shipped snapshot: a stale attempt's (``stale``), or a
    file that is not a store of the schema."""

    why: str
    stale: bool


def fence(db: Path) -> None:
    """Take the writer claim away from whoever writes the store ``db`` here: its next write
    finds it gone and stops (``StaleAttemptError``), writing nothing. For a stale attempt on a
    node whose cell the driver has given to a newer attempt."""
    conn = sqlite3.connect(db, timeout=30)
    try:
        strip_claim(conn)
    finally:
        conn.close()


class _Shipper:
    """Watches a running cell's store: sends a snapshot after every new checkpoint, and fences
    the store as soon as the driver says this attempt was replaced (a refused snapshot, or the
    driver's current attempt, asked every ``FENCE_POLL_SECONDS``)."""

    def __init__(self, db: Path, send: Callable[[bytes], Refusal | None],
                 current: Callable[[], bool]) -> None:
        self._db, self._send, self._current = db, send, current
        self._stop = threading.Event()
        self._last: int | None = None
        self.fenced = False
        self.refused: Refusal | None = None  # why the driver refused a snapshot
        self._thread = threading.Thread(target=self._watch, name="gesp-evo-shipper", daemon=True)

    def __enter__(self) -> _Shipper:
        self._thread.start()
        return self

    def _ship(self) -> None:
        if not self.fenced and (why := self._send(snapshot(self._db))) is not None:
            self.refused = why
            self._fence()

    def _fence(self) -> None:
        self.fenced = True
        fence(self._db)

    def _watch(self) -> None:
        asked = 0.0
        while not self._stop.wait(SHIP_POLL_SECONDS):
            try:
                asked += SHIP_POLL_SECONDS
                if asked >= FENCE_POLL_SECONDS and not self.fenced:
                    asked = 0.0
                    if not self._current():
                        self._fence()
                gen = _checkpoint_generation(self._db)
                if gen is not None and gen != self._last:
                    self._ship()
                    self._last = gen
            except sqlite3.Error as exc:  # a passing lock: the next look ships it
                log.warning("could not copy %s: %s", self._db, exc)

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        if self._db.is_file():  # the end (done, or as far as it got): always shipped
            self._ship()


# -- the driver-side actor -------------------------------------------------------------------
def _shared_attempt(db: Path) -> int:
    """The attempt number in the claim of a store on the shared directory (0: none)."""
    if not db.is_file():
        return 0
    conn = sqlite3.connect(db)
    try:
        claim = read_claim(conn)
    except sqlite3.Error:
        return 0
    finally:
        conn.close()
    return 0 if claim is None else claim.attempt


class Gatherer:
    """Lives on the driver's node (a Ray actor): numbers the attempts at each cell (the fencing
    tokens), hands a starting cell its shipped store, checks every snapshot a cell ships and
    writes it into the suite directory, and keeps the progress."""

    def __init__(self, out: str) -> None:
        self.out = Path(out)
        self.running: dict[str, str] = {}
        self.done: dict[str, str] = {}
        self.events: list[str] = []
        self.attempts: dict[str, int] = {}
        self.begun: dict[str, int] = {}  # attempts this driver started, by cell

    def begin(self, cell: str, node: str, ship: bool) -> tuple[int, bytes | None]:
        """A cell starts on ``node``: (its attempt number, the store it continues from, None
        for a fresh one). Attempts count up from any attempt a store on the shared directory
        names (an earlier driver's), so a newer attempt always outranks an older one."""
        self.running[cell] = node
        db = self.out / cell / DB_NAME
        before = max(self.attempts.get(cell, 0), 0 if ship else _shared_attempt(db))
        self.attempts[cell] = attempt = before + 1
        self.begun[cell] = again = self.begun.get(cell, 0) + 1
        gen = _checkpoint_generation(db)
        if again > 1 or gen is not None:
            where = "from the start" if gen is None else f"after generation {gen}"
            what = "rescheduled" if again > 1 else "resumed"
            self.events.append(f"{cell}: {what} on node {node[:8]}, {where}")
        if not ship or not db.is_file():
            return attempt, None
        return attempt, snapshot(db)

    def current(self, cell: str, attempt: int) -> bool:
        """Whether ``attempt`` is still the attempt that runs ``cell``."""
        return attempt == self.attempts.get(cell)

    def ship(self, cell: str, attempt: int, node: str, data: bytes) -> Refusal | None:
        """Keep a snapshot if it comes from the cell's current attempt and is a store of the
        schema (``check_store_file``). None when kept, else why not (also an event)."""
        if attempt != self.attempts.get(cell):
            why = (f"refused a store shipped by stale attempt {attempt} on node {node[:8]} "
                   f"(attempt {self.attempts.get(cell)} runs the cell now)")
            self.events.append(f"{cell}: {why}")
            return Refusal(why, stale=True)
        with tempfile.TemporaryDirectory(prefix="gesp-evo-gather-") as tmp:
            copy = Path(tmp) / DB_NAME
            copy.write_bytes(data)
            try:
                check_store_file(copy, f"the store shipped from node {node[:8]}")
            except GespEvoError as exc:
                self.events.append(f"{cell}: {exc}; not kept")
                self.attempts[cell] = attempt + 1  # this attempt may not write here again
                return Refusal(str(exc), stale=False)
            conn = sqlite3.connect(copy)
            try:
                strip_claim(conn)  # the driver's copy is a backup: nobody writes it
            finally:
                conn.close()
            place(self.out / cell / DB_NAME, copy.read_bytes())
        return None

    def end(self, cell: str, attempt: int) -> None:
        if attempt == self.attempts.get(cell):
            self.done[cell] = self.running.pop(cell)

    def note(self, event: str) -> None:
        """Something a cell's task saw that the driver's log must show."""
        self.events.append(event)

    def state(self) -> tuple[dict[str, str], dict[str, str], list[str]]:
        """(running cell -> node id, finished cell -> node id, every event so far)."""
        return dict(self.running), dict(self.done), list(self.events)


def scratch_dir(node: str, out: Path) -> Path:
    """This node's directory for a suite's cells: under ``$GESP_EVO_SCRATCH`` (else the system
    temporary directory), keyed by node (nodes may share a disk) and by suite directory."""
    root = Path(os.environ.get(SCRATCH_ENV) or tempfile.gettempdir()) / "gesp-evo-cells"
    return root / node[:16] / hashlib.sha1(str(out).encode()).hexdigest()[:12]


def sees_shared_dir(out: Path, driver: tuple[str, int]) -> str | None:
    """Why this node cannot use the shared suite directory ``out`` (None: it can): it must be
    there, writable, and be the driver's own (the driver's claim is in it)."""
    try:
        check_writable(out, create=False)
    except ConfigError as exc:
        return str(exc)
    try:
        with contextlib.closing(sqlite3.connect(f"file:{out / SUITE_CLAIM_FILE}?mode=ro",
                                                uri=True)) as conn:
            claim = read_claim(conn)
    except sqlite3.Error:  # no such file here
        claim = None
    if claim is None or (claim.host, claim.pid) != driver:
        return (f"--shared-dir {out}: this node sees a directory there that is not the driver's "
                "(no claim of the driver in it): is the shared filesystem mounted here?")
    return None


def _run_here(name: str, raw: dict[str, Any], labels: dict[str, str], out: Path, shared: bool,
              number: int, start: bytes | None, gatherer: Any, node: str) -> str:
    """Run the cell on this node as attempt ``number``; its one-line summary."""
    import shutil

    import ray

    if shared:
        with attempt(number):
            return run_cell(name, raw, labels, str(out / name), False)[1]
    local = scratch_dir(node, out) / name
    shutil.rmtree(local, ignore_errors=True)
    local.mkdir(parents=True)
    if start is not None:
        (local / DB_NAME).write_bytes(start)
    shipper = _Shipper(local / DB_NAME,
                       lambda b: ray.get(gatherer.ship.remote(name, number, node, b)),
                       lambda: ray.get(gatherer.current.remote(name, number)))
    try:
        with shipper, attempt(number):
            result = run_cell(name, raw, labels, str(local), False)[1]
    except StaleAttemptError:
        _raise_refusal(shipper.refused)
        raise
    finally:
        shutil.rmtree(local, ignore_errors=True)
    _raise_refusal(shipper.refused)
    return result


def _raise_refusal(refused: Refusal | None) -> None:
    """The driver refused a snapshot of this attempt: a malformed store fails the cell
    (``StoreError``), a stale attempt stops (``StaleAttemptError``)."""
    if refused is not None:
        raise (StaleAttemptError if refused.stale else StoreError)(refused.why) from None


def run_cell_task(name: str, raw: dict[str, Any], labels: dict[str, str], out: str,
                  shared: bool, gatherer: Any, driver: tuple[str, int]) -> CellEnd:
    """One cell on whatever node Ray chose (the body of the Ray task)."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    if shared and (why := sees_shared_dir(Path(out), driver)) is not None:
        ray.get(gatherer.note.remote(f"{name}: failed on node {node[:8]}: {why}"))
        return CellEnd(name, why, node, lacks_shared_dir=True)
    number, start = ray.get(gatherer.begin.remote(name, node, not shared))
    try:
        result = _run_here(name, raw, labels, Path(out), shared, number, start, gatherer, node)
    except StaleAttemptError as exc:  # the driver gave the cell to a newer attempt
        log.error("%s: attempt %d stopped: %s", name, number, exc)
        ray.get(gatherer.note.remote(f"{name}: attempt {number} on node {node[:8]} stopped, "
                                     f"writing nothing more: {exc}"))
        return CellEnd(name, f"attempt {number} stopped: {exc}", node, stale=True)
    ray.get(gatherer.end.remote(name, number))
    return CellEnd(name, result, node)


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


def check_writable(directory: Path, create: bool = True) -> None:
    """A shared suite directory must be (creatable and) writable from here."""
    probe = directory / f".gesp-evo-write-test-{socket.gethostname()}-{os.getpid()}"
    try:
        if create:
            directory.mkdir(parents=True, exist_ok=True)
        elif not directory.is_dir():
            raise FileNotFoundError(2, "no such directory")
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"--shared-dir {directory}: not writable "
                          f"({exc.strerror or exc})") from None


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
