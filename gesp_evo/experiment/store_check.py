"""Whether a store file that came from elsewhere (a cluster node's shipped backup) is a gesp-evo
store this version writes, checked before it is put where the suite's stores live.

A shipped file is bytes a Ray task sent; anyone who can run a task on the cluster can send any
bytes. Read as a store it could hold tables the schema has not (or triggers and views, SQL that
would run when the driver writes it), a newer schema, or a checkpoint whose pickled learner state
names code to run on ``resume``. So every such file is held to the schema and to the
checkpoint's allow-list (``gesp_evo.evolvers.checkpoint``) first, without building anything
from it, and refused in one line otherwise.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
from functools import cache
from pathlib import Path
from typing import Any

from gesp_evo.errors import StoreError
from gesp_evo.evolvers.checkpoint import load_es
from gesp_evo.experiment.store import _AUDITS, INNER_AUDITS, RISK_LOG, SCHEMA, SCHEMA_VERSION

#: The checkpoint key under which the learners keep a pickled pycma strategy.
_PICKLED_STATE_KEY = "es"


@cache
def schema_tables() -> dict[str, tuple[str, ...]]:
    """Every table a store may hold, with its columns in order."""
    with contextlib.closing(sqlite3.connect(":memory:")) as conn:
        conn.executescript(SCHEMA)
        for table in (_AUDITS, INNER_AUDITS, RISK_LOG):
            conn.execute(table)
        names = [r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
        return {n: tuple(r[1] for r in conn.execute(f"PRAGMA table_info({n})")) for n in names}


def _pickled_states(tree: Any) -> list[str]:
    """Every pickled learner state in a checkpoint's JSON tree (nested learners included)."""
    if isinstance(tree, dict):
        found = [v for k, v in tree.items() if k == _PICKLED_STATE_KEY and isinstance(v, str)]
        return found + [s for v in tree.values() for s in _pickled_states(v)]
    if isinstance(tree, list):
        return [s for v in tree for s in _pickled_states(v)]
    return []


def _check_tables(conn: sqlite3.Connection, what: str) -> None:
    known = schema_tables()
    for kind, name in conn.execute("SELECT type, name FROM sqlite_master"):
        if kind in ("trigger", "view"):
            raise StoreError(f"{what}: holds a {kind} ({name}), which no gesp-evo store has")
        if kind == "table" and not name.startswith("sqlite_"):
            if name not in known:
                raise StoreError(f"{what}: table {name!r} is not in the store schema")
            columns = tuple(r[1] for r in conn.execute(f"PRAGMA table_info({name})"))
            if columns != known[name]:
                raise StoreError(f"{what}: table {name!r} has columns {list(columns)}, not the "
                                 f"schema's {list(known[name])}")


def check_store_file(path: Path, what: str) -> None:
    """Refuse (``StoreError``, one line starting with ``what``) a file that is not a store of
    this schema version, or whose checkpoint names a callable outside the allow-list."""
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise StoreError(f"{what}: cannot be opened as SQLite ({exc})") from None
    try:
        if conn.execute("PRAGMA integrity_check").fetchone() != ("ok",):
            raise StoreError(f"{what}: fails SQLite's integrity check")
        _check_tables(conn, what)
        row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        if row is None or json.loads(row[0]) != SCHEMA_VERSION:
            raise StoreError(f"{what}: schema version {None if row is None else row[0]} is not "
                             f"{SCHEMA_VERSION}, the one this gesp-evo writes")
        for (state,) in conn.execute("SELECT state FROM checkpoints"):
            tree = json.loads(state)
            if not isinstance(tree, dict):
                raise StoreError(f"{what}: a checkpoint is not a JSON object")
            for pickled in _pickled_states(tree):
                load_es(pickled)  # the allow-list: refuses before anything is built
    except StoreError as exc:
        msg = str(exc)
        raise StoreError(msg if msg.startswith(what) else f"{what}: {msg}") from None
    except (sqlite3.Error, ValueError) as exc:
        raise StoreError(f"{what}: not a gesp-evo store ({type(exc).__name__}: {exc})") from None
    finally:
        conn.close()
