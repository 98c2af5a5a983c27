"""What a run's store holds, as plain rows, for the tests that compare two runs' stores.

``result_rows``: every table that records results, wall times left out (a nested run's bodies,
inner evaluations and staged bodies too). ``resolved_rows``: the flat run's results with row ids
resolved to their content, after checking that the file is sound and holds no orphan row (what
an interrupted and resumed run must equal).
"""

from __future__ import annotations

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
