"""One writer per store (issue 33): a live writer's claim refuses a second one in one line naming
it; a dead writer's claim (killed pid, reused pid, lease of another host run out) is taken over;
a writer that was taken over finds out at its next write and writes nothing; a newer attempt
takes over an older one's claim and an older attempt is refused; a clean close leaves no trace.
End to end: a second ``run`` / ``resume`` / ``compare`` on a live run's directory exits 2 with
one line, and the first run ends with the store an uninterrupted run writes."""

from __future__ import annotations

import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from gesp_evo.errors import StaleAttemptError, StoreBusyError
from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment import writer as W
from gesp_evo.experiment.store import Store
from tests.store_dumps import store_digest

ROOT = Path(__file__).resolve().parents[1]
HOST = socket.gethostname()

#: a child that takes the claim of the store in argv[1], says so, and waits for its stdin to close
_HOLDER = """
import sys
from gesp_evo.experiment.store import Store
store = Store.create(sys.argv[1], {"name": "held"})
print("claimed", flush=True)
sys.stdin.read()
store.close()
"""


def _row(i: int) -> dict:
    ev = Evaluation(fitness=float(i), steps=10, outcome="completed", stopped_by=None,
                    eligible=True, curve=None, descriptor=None, wall_seconds=0.0)
    return {"idx": i, "evaluation": ev, "cum_steps": 10 * (i + 1)}


def _holder(out: Path) -> subprocess.Popen:
    child = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert child.stdout is not None and child.stdout.readline().strip() == "claimed"
    return child


def _set_claim(db: Path, **fields) -> None:
    claim = {"host": HOST, "pid": os.getpid(), "start": None, "since": time.time(),
             "renewed": time.time(), "attempt": 1, **fields}
    with sqlite3.connect(db) as conn:
        conn.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('writer', ?)",
                     (json.dumps(claim),))


def _claim(db: Path) -> dict | None:
    with sqlite3.connect(db) as conn:
        row = conn.execute("SELECT value FROM meta WHERE key = 'writer'").fetchone()
    return None if row is None else json.loads(row[0])


def _evaluations(db: Path) -> int:
    with sqlite3.connect(db) as conn:
        return conn.execute("SELECT count(*) FROM evaluations").fetchone()[0]


def test_a_live_writer_refuses_a_second_one_in_one_line_naming_it(tmp_path):
    child = _holder(tmp_path / "run")
    try:
        with Store.open(tmp_path / "run") as store:
            store.meta()  # reading takes no claim
            with pytest.raises(StoreBusyError) as err:
                store.set_meta(status="running")
        msg = str(err.value)
        assert f"pid {child.pid} on {HOST} (attempt 1) since " in msg and " UTC;" in msg, msg
        assert "\n" not in msg
        with pytest.raises(StoreBusyError, match=f"pid {child.pid} on "):
            Store.create(tmp_path / "run", {"name": "second"})
    finally:
        child.communicate("")
    assert child.returncode == 0
    assert _claim(tmp_path / "run" / "run.db") is None  # given back at close
    with Store.open(tmp_path / "run") as store:
        store.set_meta(status="mine now")


def test_the_claim_of_a_killed_writer_is_taken_over_with_the_next_attempt(tmp_path):
    child = _holder(tmp_path / "run")
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert _claim(tmp_path / "run" / "run.db")["pid"] == child.pid
    with Store.open(tmp_path / "run") as store:
        store.claim()
        assert _claim(store.path) == {**_claim(store.path), "pid": os.getpid(), "attempt": 2}


def test_a_reused_pid_does_not_hold_the_claim(tmp_path):
    with Store.create(tmp_path / "run", {"name": "x"}):
        pass
    db = tmp_path / "run" / "run.db"
    parent = os.getppid()  # alive, but not the process that took the claim
    _set_claim(db, pid=parent, start=-1)
    with Store.open(db) as store:
        store.claim()
    _set_claim(db, pid=parent, start=W._process_start(parent))
    with Store.open(db) as store, pytest.raises(StoreBusyError, match=f"pid {parent} "):
        store.claim()


def test_the_claim_of_another_host_holds_until_its_lease_runs_out(tmp_path):
    with Store.create(tmp_path / "run", {"name": "x"}):
        pass
    db = tmp_path / "run" / "run.db"
    _set_claim(db, host="node-7.cluster", pid=1, renewed=time.time() - W.LEASE_SECONDS + 30)
    with Store.open(db) as store, pytest.raises(StoreBusyError, match="pid 1 on node-7.cluster"):
        store.set_meta(a=1)
    _set_claim(db, host="node-7.cluster", pid=1, attempt=4,
               renewed=time.time() - W.LEASE_SECONDS - 1)
    with Store.open(db) as store:
        store.set_meta(a=1)
        assert _claim(db)["attempt"] == 5 and _claim(db)["host"] == HOST


def test_a_live_writer_renews_its_lease(tmp_path, monkeypatch):
    monkeypatch.setattr(W, "LEASE_SECONDS", 0.2)
    with Store.create(tmp_path / "run", {"name": "x"}) as store:
        first = _claim(store.path)["renewed"]
        time.sleep(0.3)
        assert _claim(store.path)["renewed"] > first


def test_a_writer_taken_over_finds_out_at_its_next_write_and_writes_nothing(tmp_path):
    with W.attempt(1):
        old = Store.create(tmp_path / "run", {"name": "x"})
    old.write_generation(0, [_row(0)])
    with W.attempt(2), Store.open(tmp_path / "run") as new:
        new.claim()  # a newer attempt takes over a live older one
        with pytest.raises(StaleAttemptError) as err:
            old.write_generation(1, [_row(0), _row(1)])
        assert "attempt 1" in str(err.value) and "attempt 2" in str(err.value)
        assert "\n" not in str(err.value)
        assert _evaluations(new.path) == 1
        with pytest.raises(StaleAttemptError):
            old.set_meta(status="interrupted")
        old.close()  # gives back nothing: the claim is the new attempt's
        assert _claim(new.path)["attempt"] == 2
        new.write_generation(1, [_row(0), _row(1)])
    assert _evaluations(tmp_path / "run" / "run.db") == 3


def test_an_attempt_older_than_the_claim_is_refused_at_once(tmp_path):
    with W.attempt(3), Store.create(tmp_path / "run", {"name": "x"}) as store:
        with W.attempt(2), Store.open(tmp_path / "run") as older:
            with pytest.raises(StaleAttemptError, match="attempt 2 is stale, attempt 3"):
                older.claim()
        store.set_meta(still="mine")


def test_a_clean_close_leaves_no_trace_of_the_writer(tmp_path):
    with Store.create(tmp_path / "a", {"name": "x"}) as store:
        store.write_generation(0, [_row(0)])
    with Store.create(tmp_path / "b", {"name": "x"}) as store:
        store.write_generation(0, [_row(0)])
    with Store.open(tmp_path / "b") as store:  # a second session of the same run
        store.set_meta(status="running")
    assert _claim(tmp_path / "a" / "run.db") is None
    assert store_digest(tmp_path / "a" / "run.db") == store_digest(tmp_path / "b" / "run.db")


def test_a_suite_directory_has_one_runner(tmp_path):
    child = subprocess.Popen(
        [sys.executable, "-c", "import sys; from gesp_evo.experiment.writer import "
         "claim_directory\nwith claim_directory(sys.argv[1]):\n print('claimed', flush=True)\n"
         " sys.stdin.read()", str(tmp_path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        text=True)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "claimed"
        with pytest.raises(StoreBusyError, match=f"{tmp_path} is being written by pid "
                                                 f"{child.pid} on "):
            with W.claim_directory(tmp_path):
                pass
    finally:
        child.communicate("")
    with W.claim_directory(tmp_path):  # given back
        pass


# -- end to end, through the command line ------------------------------------------------------
def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gesp_evo.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd, env={**os.environ, "COLUMNS": "200"})


def _wait(what, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not what():
        assert proc.poll() is None and time.monotonic() < end, "the moment never came"
        time.sleep(0.05)


def _has_checkpoint(db: Path) -> bool:
    try:
        with sqlite3.connect(db) as conn:
            return conn.execute("SELECT count(*) FROM checkpoints").fetchone()[0] > 0
    except sqlite3.Error:
        return False


def _one_line_refusal(r: subprocess.CompletedProcess, pid: int) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"is being written by pid {pid} on {HOST}" in lines[0], r.stderr


PENDULUM = ["configs/classic/pendulum_gesp.yaml", "--set", "budget.steps=30000", "--quiet"]


def _refused_while_paused(argv: list[str], started, *seconds: list[str]) -> None:
    """Start ``argv`` (the first writer), pause it (SIGSTOP: alive, and still) once
    ``started()`` holds, run each of ``seconds`` as a second ``gesp-evo`` writer (each must be
    refused in one line naming the first), then let the first finish: it must exit 0."""
    first = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True)
    try:
        _wait(started, first)
        first.send_signal(signal.SIGSTOP)
        try:
            for second in seconds:
                _one_line_refusal(_cli(*second, cwd=ROOT), first.pid)
        finally:
            first.send_signal(signal.SIGCONT)
        _, err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err


@pytest.mark.slow
def test_a_second_run_or_resume_on_a_live_run_is_refused_and_the_first_is_unharmed(tmp_path):
    live, alone = tmp_path / "live", tmp_path / "alone"
    _refused_while_paused(
        [sys.executable, "-m", "gesp_evo.cli", "run", *PENDULUM, "--out", str(live)],
        lambda: _has_checkpoint(live / "run.db"),
        ["resume", str(live), "--quiet"], ["run", *PENDULUM, "--out", str(live)])
    assert _cli("run", *PENDULUM, "--out", str(alone), cwd=ROOT).returncode == 0
    assert store_digest(live / "run.db") == store_digest(alone / "run.db")


#: a suite run as ``compare`` runs it, without the report at the end
_SUITE = "import sys; from gesp_evo.experiment.suite import run_suite; " \
         "run_suite(sys.argv[1], sys.argv[2], progress=False)"


@pytest.mark.slow
def test_a_second_compare_on_a_live_suite_is_refused_and_the_first_is_unharmed(tmp_path):
    from gesp_evo.experiment.suite import run_suite

    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({
        "name": "pair", "base": str(ROOT / "configs/classic/pendulum_gesp.yaml"), "seeds": [0, 1],
        "set": {"budget.steps": 30000}, "axes": {"stopper": {"gesp": {}}}}))
    live, alone = tmp_path / "live", tmp_path / "alone"
    _refused_while_paused([sys.executable, "-c", _SUITE, str(suite), str(live)],
                          lambda: any(_has_checkpoint(db) for db in live.glob("*/run.db")),
                          ["compare", str(suite), "--out", str(live), "--quiet"])
    run_suite(suite, alone, progress=False)
    cells = sorted(p.name for p in alone.iterdir() if p.is_dir())
    assert cells == sorted(p.name for p in live.iterdir() if p.is_dir()) and len(cells) == 2
    for cell in cells:
        assert store_digest(live / cell / "run.db") == store_digest(alone / cell / "run.db"), cell
