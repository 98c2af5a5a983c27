"""A suite cell as a Ray task, on whatever node runs it: where its store lives there, the
shipper that sends its checkpoints to the driver, and the fence that stops a replaced attempt.

With shipped stores the cell writes on the node's local disk (``$GESP_EVO_SCRATCH``, else the
system's temporary directory); a thread beside the run sends a copy after every checkpoint and
at the end, and asks the driver every ``FENCE_POLL_SECONDS`` whether this attempt is still the
cell's: when it is not, or the driver refuses a copy, the thread takes the writer claim from
the local store, so the run's next write fails and it stops. With a shared directory the cell
writes its store there, after checking the directory is the driver's (it holds the driver's
writer claim); the store's own claim fences a replaced attempt.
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
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gesp_evo.errors import ConfigError, StaleAttemptError, StoreError
from gesp_evo.experiment.cells import run_cell
from gesp_evo.experiment.cluster_progress import CellEnd
from gesp_evo.experiment.cluster_stores import Refusal, checkpoint_generation, snapshot
from gesp_evo.experiment.store import DB_NAME
from gesp_evo.experiment.writer import SUITE_CLAIM_FILE, attempt, read_claim, strip_claim

log = logging.getLogger(__name__)

#: Seconds between two looks at a running cell's store for a new checkpoint.
SHIP_POLL_SECONDS = 0.2
#: Environment variable naming a node's local scratch directory for the stores of its cells.
SCRATCH_ENV = "GESP_EVO_SCRATCH"
#: Seconds between two questions of a running cell to the driver: is its attempt still current?
FENCE_POLL_SECONDS = 2.0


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
                gen = checkpoint_generation(self._db)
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
