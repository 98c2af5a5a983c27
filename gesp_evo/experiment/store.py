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

Each generation is written in one transaction, so a crash leaves the file at a generation
boundary, which is where ``resume`` continues from.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.experiment.errors import UserError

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
    curve BLOB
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
"""

DB_NAME = "run.db"


def _blob(curve: Any) -> bytes | None:
    return None if curve is None else np.asarray(curve, dtype=np.float32).tobytes()


def unblob(blob: bytes | None) -> np.ndarray | None:
    """Decode a curve blob (float32)."""
    return None if blob is None else np.frombuffer(blob, dtype=np.float32)


class Store:
    """A run's SQLite file. Use ``Store.create`` for a new run, ``Store.open`` to read/resume."""

    def __init__(self, path: Path, conn: sqlite3.Connection) -> None:
        self.path = path
        self.conn = conn

    # -- lifecycle ---------------------------------------------------------------------------
    @classmethod
    def create(cls, out_dir: str | Path, meta: dict[str, Any]) -> Store:
        out = Path(out_dir)
        path = out / DB_NAME
        if path.exists():
            raise UserError(f"{path} already exists: choose another --out or use 'gesp-evo resume'")
        out.mkdir(parents=True, exist_ok=True)
        conn = sqlite3.connect(path)
        conn.executescript(SCHEMA)
        with conn:
            conn.executemany(
                "INSERT INTO meta (key, value) VALUES (?, ?)",
                [(k, json.dumps(v)) for k, v in {**meta, "status": "running",
                                                 "started": time.time()}.items()],
            )
        return cls(path, conn)

    @classmethod
    def open(cls, path: str | Path) -> Store:
        p = Path(path)
        if p.is_dir():
            p = p / DB_NAME
        if not p.is_file():
            raise UserError(f"no run store at {p}")
        conn = sqlite3.connect(p)
        try:
            conn.execute("SELECT 1 FROM meta LIMIT 1")
        except sqlite3.DatabaseError:
            conn.close()
            raise UserError(f"{p} is not a gesp-evo run store") from None
        return cls(p, conn)

    def close(self) -> None:
        self.conn.close()

    # -- meta --------------------------------------------------------------------------------
    def set_meta(self, **items: Any) -> None:
        with self.conn:
            self.conn.executemany(
                "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                [(k, json.dumps(v)) for k, v in items.items()],
            )

    def meta(self) -> dict[str, Any]:
        return {k: json.loads(v) for k, v in self.conn.execute("SELECT key, value FROM meta")}

    # -- writing one generation --------------------------------------------------------------
    def add_genome(self, data: Any) -> int:
        cur = self.conn.execute("INSERT INTO genomes (data) VALUES (?)", (json.dumps(data),))
        return int(cur.lastrowid)

    def write_generation(
        self,
        generation: int,
        rows: Sequence[dict[str, Any]],
        best: Iterable[dict[str, Any]] = (),
        references: Iterable[dict[str, Any]] = (),
        reevaluations: Iterable[dict[str, Any]] = (),
        checkpoint: dict[str, Any] | None = None,
        keep_curves: bool = False,
    ) -> None:
        """Write a generation atomically. ``rows`` carry an ``evaluation`` record, ``cum_steps``,
        ``idx`` and an optional ``genome`` (JSON-safe) to keep; ``best``/``references`` refer to
        rows by ``idx``."""
        with self.conn:
            ids: dict[int, int] = {}
            gids: dict[int, int] = {}
            for row in rows:
                ev = row["evaluation"]
                gid = self.add_genome(row["genome"]) if row.get("genome") is not None else None
                cur = self.conn.execute(
                    "INSERT INTO evaluations (generation, idx, fitness, steps, cum_steps, outcome,"
                    " stopped_by, eligible, wall_seconds, genome_id, curve)"
                    " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        generation, row["idx"], float(ev.fitness), int(ev.steps),
                        int(row["cum_steps"]), ev.outcome, ev.stopped_by, int(bool(ev.eligible)),
                        float(ev.wall_seconds), gid, _blob(ev.curve) if keep_curves else None,
                    ),
                )
                ids[row["idx"]] = int(cur.lastrowid)
                if gid is not None:
                    gids[row["idx"]] = gid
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

    # -- reading -----------------------------------------------------------------------------
    def evaluations(self) -> dict[str, np.ndarray]:
        """Columns of the evaluations table, in order, as numpy arrays."""
        cols = ["generation", "idx", "fitness", "steps", "cum_steps", "outcome", "stopped_by",
                "eligible", "wall_seconds"]
        rows = self.conn.execute(f"SELECT {', '.join(cols)} FROM evaluations ORDER BY id").fetchall()
        out: dict[str, np.ndarray] = {}
        for i, c in enumerate(cols):
            vals = [r[i] for r in rows]
            if c in ("outcome", "stopped_by"):
                out[c] = np.array(vals, dtype=object)
            elif c in ("fitness", "wall_seconds"):
                out[c] = np.array(vals, dtype=np.float64)
            else:
                out[c] = np.array(vals, dtype=np.int64)
        return out

    def curves(self) -> list[np.ndarray | None]:
        return [unblob(b) for (b,) in self.conn.execute("SELECT curve FROM evaluations ORDER BY id")]

    def best_genome(self) -> tuple[float, Any] | None:
        row = self.conn.execute(
            "SELECT b.fitness, g.data FROM best b JOIN genomes g ON g.id = b.genome_id"
            " ORDER BY b.rowid DESC LIMIT 1"
        ).fetchone()
        return None if row is None else (float(row[0]), json.loads(row[1]))

    def reevaluations(self, kind: str | None = None) -> list[dict[str, Any]]:
        q = "SELECT generation, kind, episode, fitness, steps, outcome FROM reevaluations"
        args: tuple[Any, ...] = ()
        if kind is not None:
            q += " WHERE kind = ?"
            args = (kind,)
        keys = ("generation", "kind", "episode", "fitness", "steps", "outcome")
        return [dict(zip(keys, r, strict=True)) for r in self.conn.execute(q + " ORDER BY rowid", args)]

    def references(self) -> list[tuple[int, float, np.ndarray]]:
        return [
            (int(g), float(f), unblob(c))  # type: ignore[misc]
            for g, f, c in self.conn.execute(
                "SELECT generation, fitness, curve FROM reference ORDER BY rowid"
            )
        ]

    def last_checkpoint(self) -> tuple[int, dict[str, Any]] | None:
        row = self.conn.execute(
            "SELECT generation, state FROM checkpoints ORDER BY generation DESC LIMIT 1"
        ).fetchone()
        return None if row is None else (int(row[0]), json.loads(row[1]))

    def truncate_after(self, generation: int) -> None:
        """Drop everything written after ``generation`` (a generation that never checkpointed)."""
        with self.conn:
            for table in ("evaluations", "best", "reference", "reevaluations", "checkpoints"):
                self.conn.execute(f"DELETE FROM {table} WHERE generation > ?", (generation,))
            self.conn.execute("DELETE FROM reevaluations WHERE kind = 'final'")
