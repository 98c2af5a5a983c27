"""The store's SQLite schema, its version and migrations, and how a run's file is opened.

Tables (the storage contract in ``gesp_evo.experiment.store`` says what a reader may rely on):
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
    audits          nested runs with a false-stop audit (created by the first audit)
    inner_audits    nested runs with an inner false-stop audit (created by the first one)
    risk_log        runs with a risk budget: each generation's knob setting per level (created
                    by the first generation under one)
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from gesp_evo.errors import StoreError
from gesp_evo.experiment.store.codec import loads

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
AUDITS = """CREATE TABLE IF NOT EXISTS audits (
    generation INTEGER NOT NULL, idx INTEGER NOT NULL, halted_at INTEGER NOT NULL,
    halted_fitness REAL, best_known REAL, fitness REAL, steps INTEGER NOT NULL,
    inner_evaluations INTEGER NOT NULL, outcome TEXT NOT NULL, learning_curve BLOB,
    PRIMARY KEY (generation, idx))"""

#: The inner false-stop audit's table, created by the first inner audit
#: (``Store.write_inner_audits``): one row per audited inner evaluation, keyed by its body
#: ``(generation, idx)`` and its 1-based index ``evaluation`` in that body's inner run.
INNER_AUDITS = """CREATE TABLE IF NOT EXISTS inner_audits (
    generation INTEGER NOT NULL, idx INTEGER NOT NULL, evaluation INTEGER NOT NULL,
    inner_generation INTEGER NOT NULL, inner_idx INTEGER NOT NULL, stopped_by TEXT,
    halted_at INTEGER NOT NULL, halted_fitness REAL, best_known REAL, fitness REAL,
    steps INTEGER NOT NULL, outcome TEXT NOT NULL, setting REAL,
    PRIMARY KEY (generation, idx, evaluation))"""

#: The risk budget's log, created by the first generation run under one
#: (``Store.write_risk``): the knob setting each level's stopper had in each outer generation,
#: and the audits and false stops at that setting the controller counted when it chose it.
RISK_LOG = """CREATE TABLE IF NOT EXISTS risk_log (
    generation INTEGER NOT NULL, level TEXT NOT NULL, knob TEXT NOT NULL, setting REAL NOT NULL,
    audits INTEGER NOT NULL, false_stops INTEGER NOT NULL,
    PRIMARY KEY (generation, level))"""

#: Version of the tables above. 1: flat runs only (no ``schema_version`` in meta); 2: adds the
#: nested tables (bodies, inner_evaluations, staged_bodies, retrain); 3: ``evaluations.error``
#: (what a failed evaluation raised). An older file is read as it is (missing tables are
#: created empty, a missing column added); a newer version than this code is refused.
SCHEMA_VERSION = 3

DB_NAME = "run.db"


def connect(path: Path) -> sqlite3.Connection:
    """A connection in WAL mode (readers never block the writer, a kill never leaves a
    half-written page) with synchronous commits (a committed generation survives a power cut)."""
    conn = sqlite3.connect(path)
    try:
        conn.execute("PRAGMA journal_mode=WAL")
    except sqlite3.OperationalError:  # a read-only copy of a run is still readable
        pass
    conn.execute("PRAGMA synchronous=FULL")
    return conn


def check_version(p: Path) -> None:
    """Refuse a file that is not a run store, or one of a newer schema than this code reads."""
    conn = sqlite3.connect(p)
    try:
        row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    except sqlite3.DatabaseError:
        conn.close()
        raise StoreError(f"{p} is not a gesp-evo run store") from None
    version = 1 if row is None else loads(p, row[0], "meta 'schema_version'")
    if not isinstance(version, int) or version > SCHEMA_VERSION:
        conn.close()
        raise StoreError(f"{p}: store schema version {version!r} is newer than this gesp-evo "
                         f"reads ({SCHEMA_VERSION}); upgrade gesp-evo to open it")
    conn.close()


def upgrade(conn: sqlite3.Connection) -> None:
    """Bring an older file's tables up to this version (a version-1 file gains the empty
    nested tables, a version-1/2 file the ``error`` column); a current file is left as it is."""
    conn.executescript(SCHEMA)
    columns = {r[1] for r in conn.execute("PRAGMA table_info(evaluations)")}
    if "error" not in columns:
        conn.execute("ALTER TABLE evaluations ADD COLUMN error TEXT")
        conn.commit()
