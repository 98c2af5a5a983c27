"""The grid's rows: one CSV line per finished cell, holding what the tables need for any target,
written durably, read back, and compared column by column when a cell is verified."""

from __future__ import annotations

import csv
import io
import os
import subprocess
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import body_stoppers as bs

import gesp_evo
from at_scale import ROOT
from gesp_evo.analysis.audit import false_stop_rate
from gesp_evo.analysis.runs import load_run
from gesp_evo.experiment.store import DB_NAME, Store

#: the row's columns, in order
COLUMNS = ("arm", "seed", "digest", "budget", "direction", "bodies", "best", "best_points",
           "reeval", "halted", "audits", "audits_known", "false_stops", "regret_sum",
           "regret_max", "audit_steps", "audit_points", "inner_audits", "inner_audits_known",
           "inner_false_stops", "inner_regret_sum", "inner_regret_max", "inner_audit_steps",
           "inner_audit_points", "steps", "wall_s", "commit", "version")
#: columns added after rows were committed, each mapped to the column that says whether a row
#: has anything to give it (a row with that one empty, here a run without inner audits, has
#: not); ``grid.backfill`` fills them from the cells' stores, re-running a cell whose store is gone
ADDED = {"inner_regret_sum": "inner_audits", "inner_regret_max": "inner_audits"}
#: columns a verification does not compare: the wall time and the provenance
NOT_COMPARED = ("wall_s", "commit", "version")
Row = dict[str, str]


def _num(x: float | None) -> str:
    """A number as text that reads back to the same float ('' for None)."""
    return "" if x is None else repr(float(x))


def points_text(points: Iterable[tuple[int, float]]) -> str:
    return ";".join(f"{int(c)}:{float(v)!r}" for c, v in points)


def points_of(text: str) -> list[tuple[int, float]]:
    return [(int(c), float(v)) for c, v in (p.split(":") for p in text.split(";") if p)]


def row_text(row: Row) -> str:
    """One CSV line (with its newline) of ``row``, columns in ``COLUMNS`` order."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row.get(c, "") for c in COLUMNS])
    return buf.getvalue()


def read_rows(path: Path) -> list[Row]:
    """The rows of a results file (none when it does not exist)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return [dict(r) for r in csv.DictReader(f)]


def header_of(path: Path) -> tuple[str, ...]:
    """The columns a results file has (its first line)."""
    with path.open(newline="") as f:
        return tuple(next(csv.reader(f), []))


def append_row(path: Path, row: Row) -> None:
    """Add ``row`` to the results file durably: a new file is written whole and renamed into
    place, an existing one gets one appended line, flushed and fsynced."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.is_file():
        write_rows(path, [row])
        return
    if header_of(path) != COLUMNS:
        raise SystemExit(f"{path}: its columns are not this script's ({','.join(header_of(path))!r}):"
                         " a row appended now would not line up; --backfill brings it to the "
                         "script's columns")
    with path.open("a") as f:
        f.write(row_text(row))
        f.flush()
        os.fsync(f.fileno())


def write_rows(path: Path, rows: Sequence[Row]) -> None:
    """Rewrite the results file whole, in ``COLUMNS`` (a column new to it empty where a row has
    no value), written beside it, fsynced and renamed into place: a reader sees the old file or
    the new one, never a part."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(",".join(COLUMNS) + "\n" + "".join(row_text(r) for r in rows))
    with tmp.open("rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def provenance() -> tuple[str, str]:
    """The git commit of the code (with ``-dirty`` when it has changes outside the results) and
    the package version."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", ".",
                                ":!benchmarks/rows"], capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        head, dirty = "unknown", ""
    return head + ("-dirty" if dirty else ""), gesp_evo.__version__


def inner_audit_summary(store: Store, direction: str) -> dict[str, str]:
    """The ``inner_*`` columns: the inner audits, those with a best known, the false stops among
    them, their regret (the sum over the audits with a best known of how far the finished run
    beat it, 0 for one that did not; and the largest), the audit steps and their points
    ``cum_steps:cumulative``, each audit counted at its body's ``cum_steps``; all empty for a
    run without an inner audit (``nested.inner_audit``)."""
    audits = store.inner_audits()
    if not audits:
        return {}
    a = false_stop_rate(audits, direction, level="inner")
    return {"inner_audits": str(len(audits)), "inner_audits_known": str(a.n),
            "inner_false_stops": str(a.false_stops),
            "inner_regret_sum": _num(0.0 if a.regret_mean is None else a.regret_mean * a.n),
            "inner_regret_max": _num(a.regret_max),
            "inner_audit_steps": str(sum(int(x.steps) for x in audits)),
            "inner_audit_points": spent_points(store, audits)}


def spent_points(store: Store, audits: Sequence[Any]) -> str:
    """The audit steps as the run spent them, ``cum_steps:cumulative;...``: each audit counted
    at its body's ``cum_steps``, one point per body (the last cumulative value of its audits)."""
    at = {(b.generation, b.idx): b.cum_steps for b in store.bodies()}
    spent, last = 0, {}
    for x in audits:
        spent += int(x.steps)
        last[at[(x.generation, x.idx)]] = spent
    return ";".join(f"{c}:{v}" for c, v in sorted(last.items()))


def row_from_store(out: Path, arm: str, seed: int, dig: str, budget: int, audited: bool,
                   origin: tuple[str, str]) -> Row:
    """The summary row of the finished cell whose store is in ``out``."""
    r = load_run(out / DB_NAME)
    f = bs.facts(r, float(budget))
    with Store.open(out) as s:
        meta = s.meta()
        body_points = spent_points(s, s.audits())
        inner = inner_audit_summary(s, r.direction)
    a = false_stop_rate(f.audits, r.direction)
    row = {"arm": arm, "seed": str(seed), "digest": dig, "budget": str(budget),
           "direction": r.direction, "bodies": str(f.bodies), "best": _num(bs.best_at(f, budget)),
           "best_points": points_text(f.best_rows), "reeval": _num(f.reeval),
           "halted": str(f.halted), "steps": str(int(meta.get("steps") or 0)),
           "wall_s": f"{f.wall:.1f}", "commit": origin[0], "version": origin[1], **inner}
    if audited:
        row.update({"audits": str(len(f.audits)), "audits_known": str(a.n),
                    "false_stops": str(a.false_stops),
                    "regret_sum": _num(0.0 if a.regret_mean is None else a.regret_mean * a.n),
                    "regret_max": _num(a.regret_max), "audit_steps": str(f.audit_steps),
                    "audit_points": body_points})
    return row


def compare(new: Row, old: Row) -> list[str]:
    """The differences of two rows of one cell, one line each (none: they agree), every column
    but ``NOT_COMPARED``."""
    return [f"{c}: committed {old.get(c, '')!r}, re-run {new.get(c, '')!r}" for c in COLUMNS
            if c not in NOT_COMPARED and new.get(c, "") != old.get(c, "")]


