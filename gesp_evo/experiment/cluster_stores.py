"""A cell's store on its way from a node to the driver: consistent copies, atomic placing, and
the gatherer, the driver-side actor that numbers the attempts at each cell (the fencing tokens)
and keeps only the current attempt's copies that are stores of the schema.

A copy is SQLite's backup API under a read transaction (never a file copy of a live WAL
database), so it holds exactly the committed generations. A copy is put in place atomically, a
reader seeing the old file or the new one. Every copy a node ships is held to the schema and the
checkpoint allow-list (``store_check``) before it is kept, and its writer claim is removed: the
driver's copy is a backup that nobody writes.
"""

from __future__ import annotations

import os
import sqlite3
import tempfile
from dataclasses import dataclass
from pathlib import Path

from gesp_evo.errors import GespEvoError
from gesp_evo.experiment.store import DB_NAME
from gesp_evo.experiment.store_check import check_store_file
from gesp_evo.experiment.writer import read_claim, strip_claim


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


def checkpoint_generation(db: Path) -> int | None:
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
        gen = checkpoint_generation(db)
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
