"""The SQLite store (gesp_evo/experiment/store.py): kept curves round-trip, older schema versions
are read (and migrated) and newer ones refused."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from tests.classic_runs import small
from tests.nested_runs import run


def test_kept_curves_round_trip_through_the_store(tmp_path):
    cfg, raw = load_experiment(small(tmp_path), {"output.keep_curves": True,
                                                 "budget.steps": 1500})
    run_experiment(cfg, raw, tmp_path / "curves", progress=False)
    s = Store.open(tmp_path / "curves")
    ev, curves = s.evaluations(), s.curves()
    s.close()
    assert [len(c) for c in curves] == list(ev["steps"])
    assert all(np.float32(f) == c[-1] for f, c in zip(ev["fitness"], curves, strict=True))


def test_store_schema_version_old_files_are_read_newer_ones_refused(tmp_path):
    from gesp_evo.errors import StoreError

    db = run(tmp_path, "a", **{"budget.generations": 1})
    conn = sqlite3.connect(db)
    conn.execute("DELETE FROM meta WHERE key = 'schema_version'")  # as a version-1 file
    conn.execute("DROP TABLE bodies")
    conn.commit()
    conn.close()
    s = Store.open(db)  # read as version 1: the nested tables come back empty
    assert s.bodies() == [] and len(s.evaluations()["fitness"]) == 2
    s.close()
    conn = sqlite3.connect(db)
    conn.execute("INSERT INTO meta (key, value) VALUES ('schema_version', '99')")
    conn.commit()
    conn.close()
    with pytest.raises(StoreError, match="schema version 99 is newer than this gesp-evo reads"):
        Store.open(db)


def test_a_version_2_store_gains_the_error_column_and_keeps_its_rows(tmp_path):
    from gesp_evo.experiment import store as S

    old = S.SCHEMA.replace(",\n    error TEXT", "")
    assert old != S.SCHEMA
    conn = sqlite3.connect(tmp_path / "run.db")
    conn.executescript(old)
    with conn:
        conn.execute("INSERT INTO meta VALUES ('schema_version', '2')")
        conn.execute("INSERT INTO evaluations (generation, idx, fitness, steps, cum_steps, outcome,"
                     " eligible, wall_seconds) VALUES (0, 0, 1.5, 10, 10, 'completed', 1, 0.1)")
    conn.close()
    s = Store.open(tmp_path)
    try:
        ev = s.evaluations()
    finally:
        s.close()
    assert list(ev["fitness"]) == [1.5] and list(ev["error"]) == [None]


def test_a_store_in_a_with_block_is_closed_however_the_block_ends(tmp_path):
    Store.create(tmp_path / "run", {"name": "x"}).close()
    with Store.open(tmp_path / "run") as store:
        assert store.meta()["name"] == "x"
    with pytest.raises(sqlite3.ProgrammingError, match="closed database"):
        store.meta()
    with pytest.raises(KeyError), Store.open(tmp_path / "run") as store:
        raise KeyError("inside")
    with pytest.raises(sqlite3.ProgrammingError, match="closed database"):
        store.meta()
