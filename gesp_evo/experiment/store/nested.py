"""The store's nested family: bodies, staged bodies, inner evaluations, retraining, audits.

A nested run writes one body per row of ``evaluations`` (inside ``write_generation``, so a
body and its inner evaluations commit with their generation), stages each finished body at
once (its own transaction: a run killed mid-generation loses no finished body; ``resume``
reads them back), and keeps the two-phase retraining and the false-stop audit in tables of
their own. Readers get typed records (``records``).
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.experiment.store.codec import blob, f64, loads
from gesp_evo.experiment.store.records import (
    Audit,
    Body,
    InnerAudit,
    InnerEvaluations,
    Retrained,
    RiskSetting,
)
from gesp_evo.experiment.store.schema import AUDITS, INNER_AUDITS, RISK_LOG


class NestedRecords:
    """The nested family's writes and reads; a part of ``Store`` (which opens the file and
    holds the writer claim ``_write`` checks)."""

    path: Path
    conn: sqlite3.Connection

    def _write(self) -> contextlib.AbstractContextManager[sqlite3.Connection]:
        raise NotImplementedError  # Store's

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

    def bodies(self) -> list[Body]:
        """Every body of a nested run with its evaluation's columns, in order."""
        q = ("SELECT b.evaluation_id, b.generation, b.idx, b.inner_evaluations, b.genome,"
             " b.controller, b.learning_curve, e.fitness, e.steps, e.cum_steps, e.outcome,"
             " e.stopped_by, e.eligible FROM bodies b JOIN evaluations e ON e.id = b.evaluation_id"
             " ORDER BY b.evaluation_id")
        out = []
        for (bid, g, i, n, genome, controller, lc, fitness, steps, cum, outcome, stopped_by,
             eligible) in self.conn.execute(q):
            where = f"body {g}.{i}"
            out.append(Body(
                evaluation_id=bid, generation=g, idx=i, inner_evaluations=n,
                genome=loads(self.path, genome, f"the genome of {where}"),
                controller=(loads(self.path, controller, f"the controller of {where}")
                            if controller else None),
                learning_curve=f64(lc),  # float64: the values the outer stopper compared
                fitness=fitness, steps=steps, cum_steps=cum, outcome=outcome,
                stopped_by=stopped_by, eligible=bool(eligible)))
        return out

    def inner_evaluations(self) -> InnerEvaluations:
        """A nested run's inner evaluations as columns, in the order written."""
        cols = [f.name for f in fields(InnerEvaluations)]
        rows = self.conn.execute(
            f"SELECT {', '.join(cols)} FROM inner_evaluations ORDER BY rowid").fetchall()
        out: dict[str, np.ndarray] = {}
        for i, c in enumerate(cols):
            vals = [r[i] for r in rows]
            dtype: Any = object if c in ("outcome", "stopped_by") else (
                np.float64 if c == "fitness" else np.int64)
            out[c] = np.array(vals, dtype=dtype)
        return InnerEvaluations(**out)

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
                  r["inner_evaluations"], json.dumps(r["controller"]), blob(r["learning_curve"]))
                 for r in rows],
            )

    # -- the false-stop audit (created on first use: a run without an audit has no such table,
    # so its store, and a store written before audits existed, are unchanged) -----------------
    def _has_table(self, table: str) -> bool:
        return self.conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table'"
                                 " AND name = ?", (table,)).fetchone() is not None

    def write_audits(self, rows: Sequence[dict[str, Any]]) -> None:
        """Keep audited bodies (their own transaction, like staged bodies): body
        ``(generation, idx)``, the ``halted_at`` t and fitness, the best body known then
        (None: none yet), and the shadow learning's result and curve."""
        with self._write():
            self.conn.execute(AUDITS)
            self.conn.executemany(
                "INSERT OR REPLACE INTO audits (generation, idx, halted_at, halted_fitness,"
                " best_known, fitness, steps, inner_evaluations, outcome, learning_curve)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [(r["generation"], r["idx"], r["halted_at"], r["halted_fitness"],
                  r["best_known"], r["fitness"], r["steps"], r["inner_evaluations"],
                  r["outcome"], np.asarray(r["learning_curve"], dtype=np.float64).tobytes())
                 for r in rows])

    def audits(self) -> list[Audit]:
        """The audited bodies in submission order (none in a store without the table)."""
        if not self._has_table("audits"):
            return []
        keys = [f.name for f in fields(Audit)]
        out = []
        for r in self.conn.execute(f"SELECT {', '.join(keys)} FROM audits"
                                   " ORDER BY generation, idx"):
            d = dict(zip(keys, r, strict=True))
            d["learning_curve"] = f64(d["learning_curve"])
            out.append(Audit(**d))
        return out

    def _write_records(self, table: str, ddl: str, record: type,
                       rows: Sequence[dict[str, Any]]) -> None:
        """Keep ``rows`` (dicts with the fields of the dataclass ``record``) in ``table``,
        created by ``ddl`` on first use, in their own transaction."""
        keys = [f.name for f in fields(record)]
        with self._write():
            self.conn.execute(ddl)
            self.conn.executemany(
                f"INSERT OR REPLACE INTO {table} ({', '.join(keys)})"
                f" VALUES ({', '.join('?' * len(keys))})",
                [tuple(r[k] for k in keys) for r in rows])

    def _read_records(self, table: str, record: type, order: str) -> list[Any]:
        """The rows of ``table`` as ``record`` instances in ``order`` (none without it)."""
        if not self._has_table(table):
            return []
        keys = [f.name for f in fields(record)]
        return [record(*r) for r in self.conn.execute(
            f"SELECT {', '.join(keys)} FROM {table} ORDER BY {order}")]

    def write_inner_audits(self, rows: Sequence[dict[str, Any]]) -> None:
        """Keep audited inner evaluations (their own transaction, like the body audits): the
        fields of ``InnerAudit``, one row each."""
        self._write_records("inner_audits", INNER_AUDITS, InnerAudit, rows)

    def inner_audits(self) -> list[InnerAudit]:
        """The audited inner evaluations by body and inner index (none without the table)."""
        return self._read_records("inner_audits", InnerAudit, "generation, idx, evaluation")

    def write_risk(self, rows: Sequence[dict[str, Any]]) -> None:
        """Keep one generation's risk-budget settings (the fields of ``RiskSetting``)."""
        self._write_records("risk_log", RISK_LOG, RiskSetting, rows)

    def risk_log(self) -> list[RiskSetting]:
        """The risk budget's settings by generation and level (none without the table)."""
        return self._read_records("risk_log", RiskSetting, "generation, level")

    def retrain(self) -> list[Retrained]:
        """The two-phase retraining's results by rank (empty when none was run)."""
        keys = [f.name for f in fields(Retrained)]
        return [Retrained(*r) for r in self.conn.execute(
            f"SELECT {', '.join(keys)} FROM retrain ORDER BY rank")]
