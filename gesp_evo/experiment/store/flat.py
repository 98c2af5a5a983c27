"""A run's store: its lifecycle and writer claim, its meta, one generation's write, the flat reads.

``Store`` is the one class a reader or writer holds (``gesp_evo.experiment.store`` gives the
storage contract); the nested family's tables are its part ``NestedRecords`` (``nested``), the
SQL schema and its migrations are in ``schema``, the encodings of curves and JSON in ``codec``.

One writer per store (``gesp_evo.experiment.writer``): the first write of a ``Store`` takes the
writer claim (kept in ``meta``; a live claim of another process refuses with ``StoreBusyError``),
every write transaction checks the claim is still this writer's (``StaleAttemptError``
otherwise, nothing written), and ``close`` gives it back. Readers take no claim.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.errors import StoreError
from gesp_evo.experiment.store.codec import blob, loads, unblob, unzblob, zblob
from gesp_evo.experiment.store.nested import NestedRecords
from gesp_evo.experiment.store.records import Evaluations, Reevaluation, RunMeta
from gesp_evo.experiment.store.schema import (
    DB_NAME,
    SCHEMA,
    SCHEMA_VERSION,
    check_version,
    connect,
    upgrade,
)
from gesp_evo.experiment.writer import Writer, current_attempt, decide, read_claim


def _refuse_if_written(path: Path) -> None:
    """Raise what a writer of the store at ``path`` would be refused with now (``decide``: a
    live writer's ``StoreBusyError``, a newer attempt's ``StaleAttemptError``), if anything."""
    try:
        with contextlib.closing(sqlite3.connect(path)) as conn:
            claim = read_claim(conn)
    except sqlite3.Error:
        return
    decide(str(path.parent), claim, current_attempt())


class Store(NestedRecords):
    """A run's SQLite file. Use ``Store.create`` for a new run, ``Store.open`` to read/resume."""

    def __init__(self, path: Path, conn: sqlite3.Connection) -> None:
        self.path = path
        self.conn = conn
        self._writer: Writer | None = None  # taken by the first write

    # -- lifecycle ---------------------------------------------------------------------------
    @classmethod
    def create(cls, out_dir: str | Path, meta: dict[str, Any]) -> Store:
        """A new store ``out_dir/run.db`` (the directory is made if missing).

        Args:
            out_dir: the run's directory.
            meta: the run's metadata (resolved config, labels, seed, ...), JSON-safe.

        Returns:
            The open store, its status ``running``.

        Raises:
            StoreError: a store already exists there.
        """
        out = Path(out_dir)
        path = out / DB_NAME
        if path.exists():
            _refuse_if_written(path)
            raise StoreError(f"{path} already exists: choose another --out or use 'gesp-evo resume'")
        out.mkdir(parents=True, exist_ok=True)
        conn = connect(path)
        conn.executescript(SCHEMA)
        store = cls(path, conn)
        try:
            with store._write():
                conn.executemany(
                    "INSERT INTO meta (key, value) VALUES (?, ?)",
                    [(k, json.dumps(v)) for k, v in {**meta, "status": "running",
                                                     "schema_version": SCHEMA_VERSION,
                                                     "started": time.time()}.items()],
                )
        except sqlite3.IntegrityError:  # another process created it a moment before
            conn.close()
            _refuse_if_written(path)
            raise StoreError(f"{path} already exists: choose another --out or use "
                             "'gesp-evo resume'") from None
        except BaseException:
            conn.close()
            raise
        return store

    @classmethod
    def open(cls, path: str | Path) -> Store:
        """An existing store, by its file or its run directory (older schemas are upgraded).

        Args:
            path: ``run.db`` or the directory holding it.

        Returns:
            The open store.

        Raises:
            StoreError: no store there, not a gesp-evo store, or a newer schema than this
                version reads.
        """
        p = Path(path)
        if p.is_dir():
            p = p / DB_NAME
        if not p.is_file():
            raise StoreError(f"no run store at {p}")
        check_version(p)
        conn = connect(p)
        upgrade(conn)
        return cls(p, conn)

    def close(self) -> None:
        """Give the writer claim back (if this store wrote) and close the connection."""
        if self._writer is not None:
            self._writer.release(self.conn)
            self._writer = None
        self.conn.close()

    # -- the one writer ----------------------------------------------------------------------
    @contextlib.contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (IMMEDIATE: the write lock from its start), under the writer
        claim: taken in it by the first write, checked in it by every later one."""
        held = self._writer
        writer = held or Writer(str(self.path.parent), lambda: connect(self.path))
        with self.conn:
            try:
                self.conn.execute("BEGIN IMMEDIATE")
            except sqlite3.OperationalError:  # locked past the timeout: by a live writer?
                if held is None:
                    _refuse_if_written(self.path)
                raise
            if held is None:
                writer.take(self.conn)
            else:
                writer.check(self.conn)
            yield self.conn
        if held is None:  # the claim committed with the first write: keep and renew it
            self._writer = writer
            writer.started()

    def claim(self) -> None:
        """Take the writer claim now, before reading what a resume continues from (a store
        only one process may write: ``StoreBusyError`` names the live writer)."""
        if self._writer is None:
            with self._write():
                pass

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the store however the block ends (``with Store.open(p) as store: ...``)."""
        self.close()

    # -- meta --------------------------------------------------------------------------------
    def set_meta(self, **items: Any) -> None:
        """Set (or replace) metadata entries.

        Args:
            **items: keys and JSON-safe values.
        """
        with self._write():
            self.conn.executemany(
                "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                [(k, json.dumps(v)) for k, v in items.items()],
            )

    def meta(self) -> dict[str, Any]:
        """Every metadata entry.

        Returns:
            Key to decoded value (the config as ``"config"``, ``"status"``, ...).

        Raises:
            StoreError: an entry is not valid JSON.
        """
        return {k: loads(self.path, v, f"meta {k!r}")
                for k, v in self.conn.execute("SELECT key, value FROM meta")}

    def run_meta(self) -> RunMeta:
        """The run's metadata as a typed record (every entry still in ``entries``).

        Raises:
            StoreError: an entry is not valid JSON.
        """
        return RunMeta.from_entries(self.meta(), self.path.parent.name)

    # -- writing one generation --------------------------------------------------------------
    def add_genome(self, data: Any) -> int:
        """Keep a genome's JSON.

        Args:
            data: the JSON-safe genome (``Problem.to_json``).

        Returns:
            Its row id (the evaluations' ``genome_id``).
        """
        cur = self.conn.execute("INSERT INTO genomes (data) VALUES (?)", (json.dumps(data),))
        return int(cur.lastrowid or 0)  # always set after an INSERT

    def write_generation(
        self,
        generation: int,
        rows: Sequence[dict[str, Any]],
        best: Iterable[dict[str, Any]] = (),
        references: Iterable[dict[str, Any]] = (),
        reevaluations: Iterable[dict[str, Any]] = (),
        checkpoint: dict[str, Any] | None = None,
        keep_curves: bool = False,
        full_curves: bool = False,
    ) -> None:
        """Write a generation atomically. ``rows`` carry an ``evaluation`` record, ``cum_steps``,
        ``idx`` and an optional ``genome`` (JSON-safe) to keep; ``best``/``references`` refer to
        rows by ``idx``. ``full_curves`` (shadow runs) also keeps each curve losslessly."""
        with self._write():
            ids: dict[int, int] = {}
            gids: dict[int, int] = {}
            for row in rows:
                ev = row["evaluation"]
                gid = self.add_genome(row["genome"]) if row.get("genome") is not None else None
                cur = self.conn.execute(
                    "INSERT INTO evaluations (generation, idx, fitness, steps, cum_steps, outcome,"
                    " stopped_by, eligible, wall_seconds, genome_id, curve, error)"
                    " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        generation, row["idx"], float(ev.fitness), int(ev.steps),
                        int(row["cum_steps"]), ev.outcome, ev.stopped_by, int(bool(ev.eligible)),
                        float(ev.wall_seconds), gid, blob(ev.curve) if keep_curves else None,
                        ev.error,
                    ),
                )
                ids[row["idx"]] = int(cur.lastrowid or 0)
                if full_curves and ev.curve is not None:
                    self.conn.execute("INSERT INTO full_curves (evaluation_id, curve) VALUES (?, ?)",
                                      (ids[row["idx"]], zblob(ev.curve)))
                if gid is not None:
                    gids[row["idx"]] = gid
            for row in rows:
                if row.get("body") is not None:
                    self._write_body(generation, ids[row["idx"]], row)
            self.conn.execute("DELETE FROM staged_bodies WHERE generation <= ?", (generation,))
            for b in best:
                self.conn.execute(
                    "INSERT INTO best (evaluation_id, generation, cum_steps, fitness, genome_id)"
                    " VALUES (?, ?, ?, ?, ?)",
                    (ids[b["idx"]], generation, int(b["cum_steps"]), float(b["fitness"]),
                     gids[b["idx"]]),
                )
            for r in references:
                self.conn.execute(
                    "INSERT INTO reference (evaluation_id, generation, fitness, curve)"
                    " VALUES (?, ?, ?, ?)",
                    (ids[r["idx"]], generation, float(r["fitness"]), blob(r["curve"])),
                )
            for r in reevaluations:
                gid = gids.get(r["idx"]) if "idx" in r else self.add_genome(r["genome"])
                self.conn.execute(
                    "INSERT INTO reevaluations (generation, kind, episode, fitness, steps, outcome,"
                    " genome_id) VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (generation, r["kind"], int(r["episode"]), float(r["fitness"]),
                     int(r["steps"]), r["outcome"], gid),
                )
            if checkpoint is not None:  # only the newest is kept: resume needs no other
                self.conn.execute("DELETE FROM checkpoints")
                self.conn.execute(
                    "INSERT OR REPLACE INTO checkpoints (generation, state) VALUES (?, ?)",
                    (generation, json.dumps(checkpoint)),
                )

    # -- reading -----------------------------------------------------------------------------
    def evaluations(self) -> Evaluations:
        """The evaluations table as columns (numpy arrays), in the order written."""
        cols = [f.name for f in fields(Evaluations)]
        rows = self.conn.execute(f"SELECT {', '.join(cols)} FROM evaluations ORDER BY id").fetchall()
        out: dict[str, np.ndarray] = {}
        for i, c in enumerate(cols):
            vals = [r[i] for r in rows]
            if c in ("outcome", "stopped_by", "error"):
                out[c] = np.array(vals, dtype=object)
            elif c in ("fitness", "wall_seconds"):
                out[c] = np.array(vals, dtype=np.float64)
            else:
                out[c] = np.array(vals, dtype=np.int64)
        return Evaluations(**out)

    def curves(self) -> list[np.ndarray | None]:
        """Every evaluation's curve in order (float32 as stored; None where none was kept).

        Returns:
            One array (or None) per evaluation row.
        """
        return [unblob(b) for (b,) in self.conn.execute("SELECT curve FROM evaluations ORDER BY id")]

    def full_curves(self) -> list[np.ndarray | None]:
        """A shadow run's lossless curves, one per evaluation in order (None where none was
        kept)."""
        rows = self.conn.execute(
            "SELECT c.curve FROM evaluations e LEFT JOIN full_curves c ON c.evaluation_id = e.id"
            " ORDER BY e.id").fetchall()
        return [None if b is None else unzblob(b)
                for (b,) in rows]

    def best_genome(self) -> tuple[float, Any] | None:
        """The run's best eligible genome so far.

        Returns:
            ``(fitness, genome JSON)`` of the latest best, or None before any.

        Raises:
            StoreError: the stored genome is not valid JSON.
        """
        row = self.conn.execute(
            "SELECT b.fitness, g.data FROM best b JOIN genomes g ON g.id = b.genome_id"
            " ORDER BY b.rowid DESC LIMIT 1"
        ).fetchone()
        return None if row is None else (float(row[0]), loads(self.path, row[1], "the best genome"))

    def reevaluations(self, kind: str | None = None) -> list[Reevaluation]:
        """The no-stopping re-evaluations, in the order written.

        Args:
            kind: only ``"generation_best"`` or ``"final"`` ones (None: all).

        Returns:
            One record per row.
        """
        q = "SELECT generation, kind, episode, fitness, steps, outcome FROM reevaluations"
        args: tuple[Any, ...] = ()
        if kind is not None:
            q += " WHERE kind = ?"
            args = (kind,)
        return [Reevaluation(*r) for r in self.conn.execute(q + " ORDER BY rowid", args)]

    def references(self) -> list[tuple[int, float, np.ndarray]]:
        """GESP's successive references.

        Returns:
            ``(evaluation id, final fitness, curve)`` per reference change, in order.
        """
        return [
            (int(g), float(f), unblob(c))  # type: ignore[misc]
            for g, f, c in self.conn.execute(
                "SELECT generation, fitness, curve FROM reference ORDER BY rowid"
            )
        ]

    def last_checkpoint(self) -> tuple[int, dict[str, Any]] | None:
        """The newest checkpoint (what ``resume`` continues from).

        Returns:
            ``(generation, state)`` (state in ``RunState.checkpoint``'s shape), or None.

        Raises:
            StoreError: the checkpoint is not a JSON object.
        """
        row = self.conn.execute(
            "SELECT generation, state FROM checkpoints ORDER BY generation DESC LIMIT 1"
        ).fetchone()
        if row is None:
            return None
        what = f"the checkpoint of generation {row[0]}"
        state = loads(self.path, row[1], what)
        if not isinstance(state, dict):
            raise StoreError(f"{self.path}: {what} is not a JSON object")
        return int(row[0]), state

    def truncate_after(self, generation: int) -> None:
        """Drop everything written after ``generation`` (a generation that never checkpointed),
        and the genomes and inner evaluations only those rows referred to. Bodies staged for the
        generation right after it stay: they are exactly what its re-run would compute."""
        with self._write():
            for table in ("evaluations", "best", "reference", "reevaluations", "checkpoints",
                          "bodies"):
                self.conn.execute(f"DELETE FROM {table} WHERE generation > ?", (generation,))
            self.conn.execute("DELETE FROM reevaluations WHERE kind = 'final'")
            self.conn.execute("DELETE FROM retrain")
            for table in ("audits", "inner_audits", "risk_log"):
                if self._has_table(table):
                    self.conn.execute(f"DELETE FROM {table} WHERE generation > ?", (generation,))
            self.conn.execute("DELETE FROM staged_bodies WHERE generation > ?", (generation + 1,))
            self.conn.execute("DELETE FROM inner_evaluations WHERE body_id NOT IN"
                              " (SELECT id FROM evaluations)")
            self.conn.execute("DELETE FROM full_curves WHERE evaluation_id NOT IN"
                              " (SELECT id FROM evaluations)")
            self.conn.execute(
                "DELETE FROM genomes WHERE id NOT IN (SELECT genome_id FROM evaluations WHERE"
                " genome_id IS NOT NULL) AND id NOT IN (SELECT genome_id FROM best) AND id NOT IN"
                " (SELECT genome_id FROM reevaluations)")









