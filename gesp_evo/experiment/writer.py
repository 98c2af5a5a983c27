"""One writer per store: the writer claim (who writes, since when, its lease) and its fencing token.

Two processes writing one SQLite store interleave their generations and leave a store no single
run would write (a scheduler that requeues a job whose first copy still lives; a Ray node declared
dead while its cell still runs). So every store has at most one writer, recorded in the store
itself as a claim: the writer's host, pid, process start, when it took the claim, when it last
renewed it, and its **attempt** number, the fencing token.

- A process takes the claim at its first write (or explicitly, ``Store.claim``), inside an
  ``IMMEDIATE`` SQLite transaction, so two takers are serialised by SQLite's own lock.
- A claim is **live** while its holder is: on the same host, while its pid runs the same process
  (the start time tells a reused pid apart); on another host, while its lease is renewed (a
  thread renews it every ``LEASE_SECONDS / 4``). A live claim refuses a second writer with one
  line naming the holder (``StoreBusyError``); a dead one (SIGKILL, a lost node) is taken over,
  so ``resume`` after a kill works at once on the same host, and after ``LEASE_SECONDS`` from
  another.
- Every write transaction checks, inside the transaction, that the claim is still this
  writer's; an attempt that was taken over (a newer attempt holds the claim, or it finished and
  released it) raises ``StaleAttemptError`` there and its transaction writes nothing.
- On a cluster the driver numbers the attempts at a cell (``attempt(k)``, the attempt of the
  code that runs inside it): attempt ``k`` takes over a claim of an older attempt even while
  that one is live (Ray has replaced it; it finds out at its next write), and an attempt older
  than the claim's is refused as stale at once.
- A writer that closes cleanly removes its claim, so a finished store holds no trace of who wrote
  it and equals an uninterrupted run's row for row.
"""

from __future__ import annotations

import contextlib
import contextvars
import json
import os
import socket
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from datetime import UTC, datetime

from gesp_evo.errors import StaleAttemptError, StoreBusyError

#: Seconds a claim of another host stays live without being renewed.
LEASE_SECONDS = 60.0
#: The meta key that holds the claim (a JSON object; absent when nobody writes).
CLAIM_KEY = "writer"

_ATTEMPT: contextvars.ContextVar[int | None] = contextvars.ContextVar("gesp_evo_attempt",
                                                                       default=None)


@contextlib.contextmanager
def attempt(number: int) -> Iterator[None]:
    """Stores written inside this block belong to attempt ``number`` (numbered by a cluster's
    driver, 1 for the first): it takes over claims of older attempts and is refused by newer."""
    token = _ATTEMPT.set(number)
    try:
        yield
    finally:
        _ATTEMPT.reset(token)


def current_attempt() -> int | None:
    """The attempt the code running here belongs to (``attempt``), None outside one."""
    return _ATTEMPT.get()


def _process_start(pid: int) -> int | None:
    """The start time of process ``pid`` in clock ticks since boot (Linux), to tell a pid
    reused by another process apart; None where the system does not say."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return int(f.read().rsplit(b")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def _pid_runs(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    return True


@dataclass(frozen=True)
class Claim:
    """Who writes a store: host, pid, process start, since, last renewal, attempt number."""

    host: str
    pid: int
    start: int | None
    since: float
    renewed: float
    attempt: int

    @classmethod
    def mine(cls, attempt: int) -> Claim:
        now = time.time()
        return cls(socket.gethostname(), os.getpid(), _process_start(os.getpid()), now, now,
                   attempt)

    def same_holder(self, other: Claim) -> bool:
        return (self.host, self.pid, self.start, self.attempt) == (
            other.host, other.pid, other.start, other.attempt)

    def in_this_process(self) -> bool:
        return (self.host, self.pid) == (socket.gethostname(), os.getpid())

    def live(self, now: float | None = None) -> bool:
        """The holder may still write: its process runs (same host) or its lease is fresh."""
        if self.host == socket.gethostname():
            return _pid_runs(self.pid) and self.start in (None, _process_start(self.pid))
        return (time.time() if now is None else now) - self.renewed < LEASE_SECONDS

    def holder(self) -> str:
        since = datetime.fromtimestamp(self.since, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
        return f"pid {self.pid} on {self.host} (attempt {self.attempt}) since {since}"


def busy(where: str, claim: Claim) -> StoreBusyError:
    """The one-line refusal of a second writer, naming the live one."""
    return StoreBusyError(f"{where} is being written by {claim.holder()}; one writer per store: "
                          "wait for it to end (or stop it), then resume")


def read_claim(conn: sqlite3.Connection) -> Claim | None:
    """The claim in a store's meta, None when nobody holds it (or it is unreadable)."""
    row = conn.execute("SELECT value FROM meta WHERE key = ?", (CLAIM_KEY,)).fetchone()
    if row is None:
        return None
    try:
        return Claim(**json.loads(row[0]))
    except (TypeError, ValueError):
        return None


def _write_claim(conn: sqlite3.Connection, claim: Claim) -> None:
    conn.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                 (CLAIM_KEY, json.dumps(asdict(claim))))


def decide(where: str, current: Claim | None, wanted: int | None) -> int:
    """The attempt number a new writer of ``where`` takes, given the claim there now and the
    attempt it was started as (None: a local run or resume, numbered after the claim's).

    Raises:
        StaleAttemptError: ``wanted`` is older than the claim's attempt.
        StoreBusyError: the claim is live and not an older attempt this one replaces.
    """
    if current is None:
        return wanted or 1
    if wanted is not None and wanted < current.attempt:
        raise StaleAttemptError(f"{where}: attempt {wanted} is stale, attempt {current.attempt} "
                                f"({current.host}, pid {current.pid}) has taken the run over")
    takes_over = wanted is not None and wanted > current.attempt
    if current.live() and not current.in_this_process() and not takes_over:
        raise busy(where, current)
    return wanted if wanted is not None else current.attempt + 1


class Writer:
    """This process's claim on one store: takes it, checks it in every write, renews it,
    gives it back.

    ``connect`` opens a new connection to the store (the renewal thread needs its own)."""

    def __init__(self, where: str, connect: Callable[[], sqlite3.Connection]) -> None:
        self.where, self._connect = where, connect
        self.claim: Claim | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def take(self, conn: sqlite3.Connection) -> None:
        """Take the claim inside the caller's open IMMEDIATE transaction on ``conn``."""
        number = decide(self.where, read_claim(conn), current_attempt())
        self.claim = Claim.mine(number)
        _write_claim(conn, self.claim)

    def started(self) -> None:
        """After the transaction that took the claim committed: renew it from now on."""
        self._thread = threading.Thread(target=self._renew, name="gesp-evo-writer-lease",
                                        daemon=True)
        self._thread.start()

    def check(self, conn: sqlite3.Connection) -> None:
        """Inside a write transaction: the claim is still this writer's, else nothing is
        written (``StaleAttemptError``)."""
        assert self.claim is not None
        now = read_claim(conn)
        if now is None or not now.same_holder(self.claim):
            by = "it was released" if now is None else f"{now.holder()} holds it"
            raise StaleAttemptError(f"{self.where}: this writer ({self.claim.holder()}) was "
                                    f"taken over ({by}); it stops and writes nothing more")

    def _renew(self) -> None:
        period = LEASE_SECONDS / 4
        while not self._stop.wait(period):
            try:
                conn = self._connect()
                try:
                    with conn:
                        conn.execute("BEGIN IMMEDIATE")
                        now = read_claim(conn)
                        if now is None or self.claim is None or not now.same_holder(self.claim):
                            return  # taken over: the next write says so
                        _write_claim(conn, Claim(**{**asdict(now), "renewed": time.time()}))
                finally:
                    conn.close()
            except sqlite3.Error:
                continue  # a busy store: the next period renews it

    def release(self, conn: sqlite3.Connection) -> None:
        """Stop renewing and remove the claim if it is still this writer's."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self.claim is None:
            return
        try:
            with conn:
                conn.execute("BEGIN IMMEDIATE")
                now = read_claim(conn)
                if now is not None and now.same_holder(self.claim):
                    conn.execute("DELETE FROM meta WHERE key = ?", (CLAIM_KEY,))
        except sqlite3.Error:
            pass  # a store that cannot be written keeps the claim; its holder is gone anyway
        self.claim = None


def strip_claim(conn: sqlite3.Connection) -> None:
    """Remove the claim from a store: from a copy (a shipped backup is nobody's live store), or
    from a store whose writer must stop (the fence: its next write finds the claim gone)."""
    with conn:
        conn.execute("DELETE FROM meta WHERE key = ?", (CLAIM_KEY,))


#: The file in a suite's directory that holds the claim of the process running the suite.
SUITE_CLAIM_FILE = ".gesp-evo-writer.db"


@contextlib.contextmanager
def claim_directory(directory: str | os.PathLike[str]) -> Iterator[None]:
    """Hold the writer claim on a directory of runs (a suite's) for the block: a second
    ``compare`` on it refuses at once, before it starts (or restarts) a cell of the first.

    The claim lives in a small SQLite file of its own in the directory, under the same rules as
    a store's (same host: while the pid runs; another host: while the lease is renewed)."""
    path = os.path.join(os.fspath(directory), SUITE_CLAIM_FILE)
    os.makedirs(os.fspath(directory), exist_ok=True)

    def connect() -> sqlite3.Connection:
        conn = sqlite3.connect(path)
        conn.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        return conn

    conn = connect()
    writer = Writer(os.fspath(directory), connect)
    try:
        with conn:
            conn.execute("BEGIN IMMEDIATE")
            writer.take(conn)
        writer.started()
        yield
    finally:
        writer.release(conn)
        conn.close()
