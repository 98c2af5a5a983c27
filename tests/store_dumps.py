"""What a run's store holds, as plain rows or one digest, for the tests that compare two runs'
stores.

``result_rows``: every table that records results, wall times left out (a nested run's bodies,
inner evaluations and staged bodies too). ``resolved_rows``: the flat run's results with row ids
resolved to their content, after checking that the file is sound and holds no orphan row (what
an interrupted and resumed run must equal). ``store_digest``: one SHA-256 over every table, minus
what the clock decides (``tests/test_behaviour_hashes.py`` records it per config family).
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from pathlib import Path
from typing import Any


def resolved_rows(db: Path) -> dict[str, Any]:
    """A store's content with row ids resolved (what must equal an uninterrupted run's), after
    checking the file is sound and holds no orphan row."""
    conn = sqlite3.connect(db)
    try:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        orphans = {
            "genomes": "SELECT COUNT(*) FROM genomes WHERE id NOT IN (SELECT genome_id FROM"
                       " evaluations WHERE genome_id IS NOT NULL) AND id NOT IN (SELECT genome_id"
                       " FROM best) AND id NOT IN (SELECT genome_id FROM reevaluations)",
            "best": "SELECT COUNT(*) FROM best WHERE evaluation_id NOT IN (SELECT id FROM"
                    " evaluations) OR genome_id NOT IN (SELECT id FROM genomes)",
            "reference": "SELECT COUNT(*) FROM reference WHERE evaluation_id NOT IN"
                         " (SELECT id FROM evaluations)",
            "reevaluations": "SELECT COUNT(*) FROM reevaluations WHERE genome_id NOT IN"
                             " (SELECT id FROM genomes)",
        }
        for table, q in orphans.items():
            assert conn.execute(q).fetchone()[0] == 0, f"orphan rows in {table}"
        queries = {
            "evaluations": "SELECT e.generation, e.idx, e.fitness, e.steps, e.cum_steps,"
                           " e.outcome, e.stopped_by, e.eligible, e.error, e.curve, g.data"
                           " FROM evaluations e LEFT JOIN genomes g ON g.id = e.genome_id"
                           " ORDER BY e.id",
            "best": "SELECT e.generation, e.idx, b.cum_steps, b.fitness, g.data FROM best b"
                    " JOIN evaluations e ON e.id = b.evaluation_id JOIN genomes g"
                    " ON g.id = b.genome_id ORDER BY b.rowid",
            "reference": "SELECT e.generation, e.idx, r.fitness, r.curve FROM reference r"
                         " JOIN evaluations e ON e.id = r.evaluation_id ORDER BY r.rowid",
            "reevaluations": "SELECT r.generation, r.kind, r.episode, r.fitness, r.steps,"
                             " r.outcome, g.data FROM reevaluations r JOIN genomes g"
                             " ON g.id = r.genome_id ORDER BY r.rowid",
            "genomes": "SELECT COUNT(*) FROM genomes",
            "checkpoint": "SELECT generation FROM checkpoints",
        }
        return {k: conn.execute(q).fetchall() for k, q in queries.items()}
    finally:
        conn.close()


def result_rows(db: Path) -> dict[str, list[tuple]]:
    """Every table that records results, wall times left out (they are the only non-result)."""
    conn = sqlite3.connect(db)
    try:
        out = {
            "evaluations": conn.execute(
                "SELECT generation, idx, fitness, steps, cum_steps, outcome, stopped_by, eligible,"
                " genome_id FROM evaluations ORDER BY id").fetchall(),
            "bodies": conn.execute(
                "SELECT evaluation_id, generation, idx, inner_evaluations, genome, controller,"
                " learning_curve FROM bodies ORDER BY evaluation_id").fetchall(),
            "inner": conn.execute("SELECT * FROM inner_evaluations ORDER BY rowid").fetchall(),
            "genomes": conn.execute("SELECT * FROM genomes ORDER BY id").fetchall(),
            "best": conn.execute("SELECT * FROM best ORDER BY rowid").fetchall(),
            "reference": conn.execute("SELECT * FROM reference ORDER BY rowid").fetchall(),
            "staged": conn.execute("SELECT * FROM staged_bodies").fetchall(),
        }
    finally:
        conn.close()
    return out


_CLOCK_META = {"started", "finished", "status", "wall_seconds", "elapsed"}


def _strip_wall(value: Any) -> Any:
    if isinstance(value, str) and value.startswith("gASV"):
        return "<pickle>"  # pycma's pickled ES holds its own wall-clock timer
    if isinstance(value, dict):
        return {k: _strip_wall(v) for k, v in value.items() if "wall" not in k}
    if isinstance(value, list):
        return [_strip_wall(v) for v in value]
    return value


def store_digest(db: Path) -> str:
    """SHA-256 over every table's rows, in primary-key order, minus what the clock decides."""
    conn = sqlite3.connect(db)
    h = hashlib.sha256()
    try:
        tables = [r[0] for r in conn.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")]
        for table in tables:
            cols = [r[1] for r in conn.execute(f"PRAGMA table_info({table})")]
            keep = [c for c in cols if c != "wall_seconds"]
            rows = conn.execute(f"SELECT {', '.join(keep)} FROM {table} ORDER BY rowid").fetchall()
            h.update(table.encode())
            for row in rows:
                if table == "meta" and row[0] in _CLOCK_META:
                    continue
                if table == "meta" and row[0] == "config":
                    continue  # the config echo: covered by the behaviour itself
                if table == "checkpoints":
                    row = (row[0], json.dumps(_strip_wall(json.loads(row[1])), sort_keys=True))
                h.update(repr(row).encode())
    finally:
        conn.close()
    return h.hexdigest()
