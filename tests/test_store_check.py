"""A store shipped from a cluster node is held to the schema and the checkpoint allow-list
before the driver keeps it (issue 33): a crafted one (a table or a trigger the schema has not,
a checkpoint naming a class outside the allow-list, bytes that are no SQLite file) never
reaches the suite directory, and the driver's log says why in one line; a store from an
attempt the driver has since replaced is refused as stale."""

from __future__ import annotations

import base64
import json
import os
import pickle
import sqlite3
from pathlib import Path

import pytest

from gesp_evo.errors import StoreError
from gesp_evo.experiment.cluster_stores import Gatherer, snapshot
from gesp_evo.experiment.config import validate_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store_check import check_store_file, schema_tables

RUN = {
    "name": "shipped", "seed": 1,
    "task": {"type": "gym", "env_id": "Pendulum-v1", "t_max": 50, "policy": {"type": "linear"}},
    "learner": {"type": "cmaes", "sigma0": 1.0, "popsize": 4},
    "stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
    "budget": {"generations": 2},
    "output": {"checkpoint_every": 1},
}


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> bytes:
    """The bytes of a real store with a checkpoint that holds a pickled pycma strategy."""
    out = tmp_path_factory.mktemp("run")
    run_experiment(validate_experiment(RUN, "test"), RUN, out, progress=False)
    return snapshot(out / "run.db")


def _edited(data: bytes, tmp_path: Path, *sql: str) -> Path:
    path = tmp_path / "crafted.db"
    path.write_bytes(data)
    with sqlite3.connect(path) as conn:
        for statement in sql:
            conn.execute(statement)
    return path


class _Payload:
    def __reduce__(self):
        return (os.system, ("echo owned",))


def _with_pickle(data: bytes, tmp_path: Path) -> Path:
    path = _edited(data, tmp_path)
    with sqlite3.connect(path) as conn:
        gen, state = conn.execute("SELECT generation, state FROM checkpoints").fetchone()
        tree = json.loads(state)
        assert "es" in tree["learner"]  # the place a learner keeps its pickled strategy
        tree["learner"]["es"] = base64.b64encode(pickle.dumps(_Payload())).decode()
        conn.execute("UPDATE checkpoints SET state = ? WHERE generation = ?",
                     (json.dumps(tree), gen))
    return path


def test_a_real_store_passes(store, tmp_path):
    check_store_file(_edited(store, tmp_path), "shipped")


@pytest.mark.parametrize(("craft", "needle"), [
    (lambda d, t: _edited(d, t, "CREATE TABLE loot (x)"), "table 'loot' is not in the store schema"),
    (lambda d, t: _edited(d, t, "CREATE TRIGGER t AFTER INSERT ON meta BEGIN DELETE FROM best; END"),
     "holds a trigger (t)"),
    (lambda d, t: _edited(d, t, "ALTER TABLE best ADD COLUMN extra"), "table 'best' has columns"),
    (lambda d, t: _edited(d, t, "UPDATE meta SET value = '99' WHERE key = 'schema_version'"),
     "schema version 99 is not"),
    (_with_pickle, "names posix.system, which no gesp-evo checkpoint holds"),
    (lambda d, t: (t / "junk.db", (t / "junk.db").write_bytes(b"not sqlite" * 100))[0],
     "not a gesp-evo store"),
], ids=["extra-table", "trigger", "extra-column", "newer-schema", "pickle", "not-sqlite"])
def test_a_crafted_store_is_refused_in_one_line(store, tmp_path, craft, needle):
    with pytest.raises(StoreError) as err:
        check_store_file(craft(store, tmp_path), "the store shipped from node ab12")
    msg = str(err.value)
    assert msg.startswith("the store shipped from node ab12: ") and needle in msg, msg
    assert "\n" not in msg


def test_the_gatherer_keeps_no_crafted_store_and_no_stale_attempt(store, tmp_path):
    out = tmp_path / "suite"
    gatherer = Gatherer(str(out))
    attempt, start = gatherer.begin("cell", "node-a-0123456789", True)
    assert (attempt, start) == (1, None)
    crafted = _with_pickle(store, tmp_path).read_bytes()
    refused = gatherer.ship("cell", attempt, "node-a-0123456789", crafted)
    assert refused is not None and not refused.stale and "posix.system" in refused.why
    assert not (out / "cell").exists()  # never reached the suite directory
    *_, events = gatherer.state()
    assert events == [f"cell: {refused.why}; not kept"]
    # the refused attempt may not write again; the cell's next attempt may
    assert gatherer.ship("cell", attempt, "node-a-0123456789", store).stale
    attempt, _ = gatherer.begin("cell", "node-b-0123456789", True)
    assert attempt == 3 and gatherer.ship("cell", attempt, "node-b-0123456789", store) is None
    assert (out / "cell" / "run.db").read_bytes() != b""
    check_store_file(out / "cell" / "run.db", "kept")
    assert gatherer.ship("cell", 2, "node-a-0123456789", store).why.startswith(
        "refused a store shipped by stale attempt 2 on node node-a-0 (attempt 3 runs")


def test_the_schema_the_check_holds_to_is_the_store_s():
    tables = schema_tables()
    assert {"meta", "evaluations", "checkpoints", "bodies", "audits"} <= set(tables)
    assert tables["meta"] == ("key", "value")
