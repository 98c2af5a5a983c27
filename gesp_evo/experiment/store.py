"""One SQLite file per run: the record the analysis reads, and the checkpoints ``resume`` uses.

Tables:
    meta            key/value: resolved config (JSON), raw config, labels, status, timings
    evaluations     one row per evaluation: generation, index, fitness, steps, cumulative steps,
                    outcome, stopped_by, eligible, wall time, genome id (set when kept), curve
    genomes         JSON of the candidates worth keeping (each new best, each generation's best)
    best            every improvement of the best eligible solution
    reference       every change of GESP's reference curve (float32 blob)
    reevaluations   no-stopping re-evaluations (each generation's best, the final best)
    checkpoints     learner/stopper/counter state after the last checkpointed generation (JSON)
    bodies          nested runs: one row per body (linked to its row in evaluations): genome,
                    learned controller, inner evaluation count, learning curve
    inner_evaluations  nested runs: every inner evaluation, linked to its body
    staged_bodies   nested runs: bodies finished in a generation not yet written (resume input)
    retrain         nested runs: the two-phase retraining of the best bodies
    full_curves     shadow runs: every evaluation's whole curve, float64, zlib-compressed (the
                    exact values a stopper would have seen, for ``gesp-evo shadow``)

Each generation is written in one transaction, so a crash leaves the file at a generation
boundary, which is where ``resume`` continues from. The file is in WAL mode with full
synchronisation: a process killed at any moment (even mid-commit) leaves a file that
``PRAGMA integrity_check`` finds clean and that holds every committed generation.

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
import zlib
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.errors import StoreError
from gesp_evo.experiment.writer import Writer, current_attempt, decide, read_claim

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS evaluations (
    id INTEGER PRIMARY KEY,
    generation INTEGER NOT NULL,
    idx INTEGER NOT NULL,
    fitness REAL NOT NULL,
    steps INTEGER NOT NULL,
    cum_steps INTEGER NOT NULL,
    outcome TEXT NOT NULL,
    stopped_by TEXT,
    eligible INTEGER NOT NULL,
    wall_seconds REAL NOT NULL,
    genome_id INTEGER,
    curve BLOB,
    error TEXT
);
CREATE TABLE IF NOT EXISTS genomes (id INTEGER PRIMARY KEY, data TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS best (
    evaluation_id INTEGER NOT NULL, generation INTEGER NOT NULL, cum_steps INTEGER NOT NULL,
    fitness REAL NOT NULL, genome_id INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS reference (
    evaluation_id INTEGER NOT NULL, generation INTEGER NOT NULL, fitness REAL NOT NULL,
    curve BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS reevaluations (
    generation INTEGER NOT NULL, kind TEXT NOT NULL, episode INTEGER NOT NULL,
    fitness REAL NOT NULL, steps INTEGER NOT NULL, outcome TEXT NOT NULL,
    genome_id INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS checkpoints (generation INTEGER PRIMARY KEY, state TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS bodies (
    evaluation_id INTEGER PRIMARY KEY, generation INTEGER NOT NULL, idx INTEGER NOT NULL,
    inner_evaluations INTEGER NOT NULL, genome TEXT NOT NULL, controller TEXT,
    learning_curve BLOB
);
CREATE TABLE IF NOT EXISTS inner_evaluations (
    body_id INTEGER NOT NULL, inner_generation INTEGER NOT NULL, idx INTEGER NOT NULL,
    fitness REAL NOT NULL, steps INTEGER NOT NULL, outcome TEXT NOT NULL, stopped_by TEXT,
    eligible INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS staged_bodies (
    generation INTEGER NOT NULL, idx INTEGER NOT NULL, data TEXT NOT NULL,
    PRIMARY KEY (generation, idx)
);
CREATE TABLE IF NOT EXISTS full_curves (
    evaluation_id INTEGER PRIMARY KEY, curve BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS retrain (
    rank INTEGER PRIMARY KEY, evaluation_id INTEGER NOT NULL, first_fitness REAL NOT NULL,
    fitness REAL NOT NULL, steps INTEGER NOT NULL, inner_evaluations INTEGER NOT NULL,
    controller TEXT, learning_curve BLOB
);
"""

#: The false-stop audit's table, created by the first audit (``Store.write_audits``).
_AUDITS = """CREATE TABLE IF NOT EXISTS audits (
    generation INTEGER NOT NULL, idx INTEGER NOT NULL, halted_at INTEGER NOT NULL,
    halted_fitness REAL, best_known REAL, fitness REAL, steps INTEGER NOT NULL,
    inner_evaluations INTEGER NOT NULL, outcome TEXT NOT NULL, learning_curve BLOB,
    PRIMARY KEY (generation, idx))"""

#: Version of the tables above. 1: flat runs only (no ``schema_version`` in meta); 2: adds the
#: nested tables (bodies, inner_evaluations, staged_bodies, retrain); 3: ``evaluations.error``
#: (what a failed evaluation raised). An older file is read as it is (missing tables are
#: created empty, a missing column added); a newer version than this code is refused.
SCHEMA_VERSION = 3

DB_NAME = "run.db"


def _connect(path: Path) -> sqlite3.Connection:
    """A connection in WAL mode (readers never block the writer, a kill never leaves a
    half-written page) with synchronous commits (a committed generation survives a power cut)."""
    conn = sqlite3.connect(path)
    try:
        conn.execute("PRAGMA journal_mode=WAL")
    except sqlite3.OperationalError:  # a read-only copy of a run is still readable
        pass
    conn.execute("PRAGMA synchronous=FULL")
    return conn


def _refuse_if_written(path: Path) -> None:
    """Raise what a writer of the store at ``path`` would be refused with now (``decide``: a
    live writer's ``StoreBusyError``, a newer attempt's ``StaleAttemptError``), if anything."""
    try:
        with contextlib.closing(sqlite3.connect(path)) as conn:
            claim = read_claim(conn)
    except sqlite3.Error:
        return
    decide(str(path.parent), claim, current_attempt())


def _blob(curve: Any) -> bytes | None:
    return None if curve is None else np.asarray(curve, dtype=np.float32).tobytes()


def unblob(blob: bytes | None) -> np.ndarray | None:
    """Decode a curve blob (float32)."""
    return None if blob is None else np.frombuffer(blob, dtype=np.float32)


def _zblob(curve: Any) -> bytes:
    return zlib.compress(np.asarray(curve, dtype=np.float64).tobytes(), 6)


def _loads(path: Path, text: Any, what: str) -> Any:
    """A JSON column's value; a row that is not JSON (a damaged or hand-edited store) is a
    ``StoreError`` naming the file and the row, not a decoder traceback."""
    try:
        return json.loads(text)
    except (TypeError, ValueError) as exc:
        detail = f"{exc.msg}, line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else exc
        raise StoreError(f"{path}: {what} is not JSON ({detail})") from None


class Store:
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
        conn = _connect(path)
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
        conn = sqlite3.connect(p)
        try:
            row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        except sqlite3.DatabaseError:
            conn.close()
            raise StoreError(f"{p} is not a gesp-evo run store") from None
        version = 1 if row is None else _loads(p, row[0], "meta 'schema_version'")
        if not isinstance(version, int) or version > SCHEMA_VERSION:
            conn.close()
            raise StoreError(f"{p}: store schema version {version!r} is newer than this gesp-evo "
                             f"reads ({SCHEMA_VERSION}); upgrade gesp-evo to open it")
        conn.close()
        conn = _connect(p)
        conn.executescript(SCHEMA)  # a version-1 file gains the (empty) nested tables
        columns = {r[1] for r in conn.execute("PRAGMA table_info(evaluations)")}
        if "error" not in columns:  # a version-1/2 file gains the error column
            conn.execute("ALTER TABLE evaluations ADD COLUMN error TEXT")
            conn.commit()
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
        writer = held or Writer(str(self.path.parent), lambda: _connect(self.path))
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
        return {k: _loads(self.path, v, f"meta {k!r}")
                for k, v in self.conn.execute("SELECT key, value FROM meta")}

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
                        float(ev.wall_seconds), gid, _blob(ev.curve) if keep_curves else None,
                        ev.error,
                    ),
                )
                ids[row["idx"]] = int(cur.lastrowid or 0)
                if full_curves and ev.curve is not None:
                    self.conn.execute("INSERT INTO full_curves (evaluation_id, curve) VALUES (?, ?)",
                                      (ids[row["idx"]], _zblob(ev.curve)))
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
                    (ids[r["idx"]], generation, float(r["fitness"]), _blob(r["curve"])),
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

    def _write_body(self, generation: int, bid: int, row: dict[str, Any]) -> None:
        """A nested run's body row and its inner evaluations (inside ``write_generation``)."""
        ev = row["evaluation"]
        self.conn.execute(
            "INSERT INTO bodies (evaluation_id, generation, idx, inner_evaluations, genome,"
            " controller, learning_curve) VALUES (?, ?, ?, ?, ?, ?, ?)",
            (bid, generation, row["idx"], int(ev.extra.get("inner_evaluations", 0)),
             json.dumps(row["body"]["genome"]), json.dumps(ev.extra.get("controller")),
             None if ev.curve is None else np.asarray(ev.curve, dtype=np.float64).tobytes()),
        )
        self.conn.executemany(
            "INSERT INTO inner_evaluations (body_id, inner_generation, idx, fitness, steps,"
            " outcome, stopped_by, eligible) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            [(bid, r["generation"], r["idx"], r["fitness"], r["steps"], r["outcome"],
              r["stopped_by"], int(r["eligible"])) for r in ev.extra.get("inner", [])],
        )

    # -- reading -----------------------------------------------------------------------------
    def evaluations(self) -> dict[str, np.ndarray]:
        """Columns of the evaluations table, in order, as numpy arrays."""
        cols = ["generation", "idx", "fitness", "steps", "cum_steps", "outcome", "stopped_by",
                "eligible", "wall_seconds", "error"]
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
        return out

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
        return [None if b is None else np.frombuffer(zlib.decompress(b), dtype=np.float64)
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
        return None if row is None else (float(row[0]), _loads(self.path, row[1], "the best genome"))

    def reevaluations(self, kind: str | None = None) -> list[dict[str, Any]]:
        """The no-stopping re-evaluations, in the order written.

        Args:
            kind: only ``"generation_best"`` or ``"final"`` ones (None: all).

        Returns:
            One dict per row: generation, kind, episode, fitness, steps, outcome.
        """
        q = "SELECT generation, kind, episode, fitness, steps, outcome FROM reevaluations"
        args: tuple[Any, ...] = ()
        if kind is not None:
            q += " WHERE kind = ?"
            args = (kind,)
        keys = ("generation", "kind", "episode", "fitness", "steps", "outcome")
        return [dict(zip(keys, r, strict=True)) for r in self.conn.execute(q + " ORDER BY rowid", args)]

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
        state = _loads(self.path, row[1], what)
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
            if self._has_audits():
                self.conn.execute("DELETE FROM audits WHERE generation > ?", (generation,))
            self.conn.execute("DELETE FROM staged_bodies WHERE generation > ?", (generation + 1,))
            self.conn.execute("DELETE FROM inner_evaluations WHERE body_id NOT IN"
                              " (SELECT id FROM evaluations)")
            self.conn.execute("DELETE FROM full_curves WHERE evaluation_id NOT IN"
                              " (SELECT id FROM evaluations)")
            self.conn.execute(
                "DELETE FROM genomes WHERE id NOT IN (SELECT genome_id FROM evaluations WHERE"
                " genome_id IS NOT NULL) AND id NOT IN (SELECT genome_id FROM best) AND id NOT IN"
                " (SELECT genome_id FROM reevaluations)")

    # -- nested runs -------------------------------------------------------------------------
    def stage_body(self, generation: int, idx: int, data: str) -> None:
        """Keep a finished body at once (its own transaction): a run killed mid-generation
        then loses no finished body."""
        with self._write():
            self.conn.execute("INSERT OR REPLACE INTO staged_bodies (generation, idx, data)"
                              " VALUES (?, ?, ?)", (generation, idx, data))

    def staged_bodies(self, generation: int) -> dict[int, str]:
        """The bodies of ``generation`` finished before an interruption.

        Args:
            generation: the outer generation.

        Returns:
            Body index to its evaluation JSON (``nested.evaluation_to_json``).
        """
        return dict(self.conn.execute(
            "SELECT idx, data FROM staged_bodies WHERE generation = ?", (generation,)))

    def bodies(self) -> list[dict[str, Any]]:
        """Every body of a nested run with its evaluation's columns, in order."""
        q = ("SELECT b.evaluation_id, b.generation, b.idx, b.inner_evaluations, b.genome,"
             " b.controller, b.learning_curve, e.fitness, e.steps, e.cum_steps, e.outcome,"
             " e.stopped_by, e.eligible FROM bodies b JOIN evaluations e ON e.id = b.evaluation_id"
             " ORDER BY b.evaluation_id")
        keys = ("evaluation_id", "generation", "idx", "inner_evaluations", "genome", "controller",
                "learning_curve", "fitness", "steps", "cum_steps", "outcome", "stopped_by",
                "eligible")
        out = []
        for r in self.conn.execute(q):
            d = dict(zip(keys, r, strict=True))
            where = f"body {d['generation']}.{d['idx']}"
            d["genome"] = _loads(self.path, d["genome"], f"the genome of {where}")
            d["controller"] = (_loads(self.path, d["controller"], f"the controller of {where}")
                               if d["controller"] else None)
            lc = d["learning_curve"]  # float64: the values the outer stopper compared
            d["learning_curve"] = None if lc is None else np.frombuffer(lc, dtype=np.float64)
            d["eligible"] = bool(d["eligible"])
            out.append(d)
        return out

    def inner_evaluations(self) -> dict[str, np.ndarray]:
        cols = ["body_id", "inner_generation", "idx", "fitness", "steps", "outcome", "stopped_by",
                "eligible"]
        rows = self.conn.execute(
            f"SELECT {', '.join(cols)} FROM inner_evaluations ORDER BY rowid").fetchall()
        out: dict[str, np.ndarray] = {}
        for i, c in enumerate(cols):
            vals = [r[i] for r in rows]
            dtype: Any = object if c in ("outcome", "stopped_by") else (
                np.float64 if c == "fitness" else np.int64)
            out[c] = np.array(vals, dtype=dtype)
        return out

    def write_retrain(self, rows: Sequence[dict[str, Any]]) -> None:
        """Keep the two-phase retraining's results (replacing any earlier ones).

        Args:
            rows: per retrained body: rank, evaluation_id, first_fitness, fitness, steps,
                inner_evaluations, controller, learning_curve.
        """
        with self._write():
            self.conn.execute("DELETE FROM retrain")
            self.conn.executemany(
                "INSERT INTO retrain (rank, evaluation_id, first_fitness, fitness, steps,"
                " inner_evaluations, controller, learning_curve) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                [(r["rank"], r["evaluation_id"], r["first_fitness"], r["fitness"], r["steps"],
                  r["inner_evaluations"], json.dumps(r["controller"]), _blob(r["learning_curve"]))
                 for r in rows],
            )

    # -- the false-stop audit (created on first use: a run without an audit has no such table,
    # so its store, and a store written before audits existed, are unchanged) -----------------
    def _has_audits(self) -> bool:
        return self.conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table'"
                                 " AND name = 'audits'").fetchone() is not None

    def write_audits(self, rows: Sequence[dict[str, Any]]) -> None:
        """Keep audited bodies (their own transaction, like staged bodies): body
        ``(generation, idx)``, the ``halted_at`` t and fitness, the best body known then
        (None: none yet), and the shadow learning's result and curve."""
        with self._write():
            self.conn.execute(_AUDITS)
            self.conn.executemany(
                "INSERT OR REPLACE INTO audits (generation, idx, halted_at, halted_fitness,"
                " best_known, fitness, steps, inner_evaluations, outcome, learning_curve)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [(r["generation"], r["idx"], r["halted_at"], r["halted_fitness"],
                  r["best_known"], r["fitness"], r["steps"], r["inner_evaluations"],
                  r["outcome"], np.asarray(r["learning_curve"], dtype=np.float64).tobytes())
                 for r in rows])

    def audits(self) -> list[dict[str, Any]]:
        """The audited bodies in submission order (none in a store without the table)."""
        if not self._has_audits():
            return []
        keys = ("generation", "idx", "halted_at", "halted_fitness", "best_known", "fitness",
                "steps", "inner_evaluations", "outcome", "learning_curve")
        out = []
        for r in self.conn.execute(f"SELECT {', '.join(keys)} FROM audits"
                                   " ORDER BY generation, idx"):
            d = dict(zip(keys, r, strict=True))
            lc = d["learning_curve"]
            d["learning_curve"] = None if lc is None else np.frombuffer(lc, dtype=np.float64)
            out.append(d)
        return out

    def retrain(self) -> list[dict[str, Any]]:
        """The two-phase retraining's results by rank (empty when none was run).

        Returns:
            One dict per body: rank, evaluation_id, first_fitness, fitness, steps,
            inner_evaluations.
        """
        keys = ("rank", "evaluation_id", "first_fitness", "fitness", "steps", "inner_evaluations")
        return [dict(zip(keys, r, strict=True)) for r in self.conn.execute(
            f"SELECT {', '.join(keys)} FROM retrain ORDER BY rank")]
