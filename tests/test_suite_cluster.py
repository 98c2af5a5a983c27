"""A suite on a Ray cluster ends with the stores a local ``compare --jobs 1`` writes, bit for
bit (every results table, minus what the clock decides), also when a node is lost mid-cell or
the driver is killed and the same command run again; and bad input fails before any cell runs.

One cluster on this machine serves the whole module: a head node without CPUs (it hosts the
driver and its gatherer, like a cluster's login node) and two 1-CPU worker nodes, each writing
its cells' stores under its own temporary "local disk" (``GESP_EVO_SCRATCH``), so the driver's
stores can only have got there by shipping. The drivers run as subprocesses (they are killed, or lose a
node under them). The node-loss test removes a node for good, so it runs last.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shlex
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest
import yaml

from gesp_evo.experiment.cluster_node import scratch_dir
from gesp_evo.experiment.suite import run_suite
from gesp_evo.experiment.writer import SUITE_CLAIM_FILE
from tests.requirements import missing
from tests.store_dumps import store_digest

ray = pytest.importorskip("ray", reason="needs the ray extra (a dev dependency)")
ray_cluster_utils = pytest.importorskip("ray.cluster_utils", reason="needs the ray extra")

# one worker runs them all: the module's cluster and local compare are built once, not on
# every pytest-xdist worker that gets one of its tests
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("cluster")]

ROOT = Path(__file__).resolve().parents[1]


def _tiny_suite(path: Path, only: tuple[str, ...] | None = None) -> Path:
    """Four cells, one per family: gym (GESP and standard), 2D, nested 2D; seconds each
    (``only``: those of them)."""

    def load(p: str) -> dict:
        return yaml.safe_load((ROOT / p).read_text())

    keys = ("task", "learner", "stopper", "reevaluate", "stopper_sync")
    flat, nested = load("configs/modular2d/lsystem_gesp.yaml"), load(
        "configs/nested/lsystem_gesp_two_level.yaml")
    twod = {k: flat[k] for k in keys} | {"budget": {"steps": 20000}}
    twod["task"].update(t_max=1200, reeval_t_max=1500)
    twod["learner"]["population"] = 10
    two = {k: nested[k] for k in (*keys, "nested")} | {"budget": {"steps": 15000}}
    two["task"].update(t_max=800, reeval_t_max=800)
    two["learner"].update({"mu": 2, "lambda": 2})
    two["nested"].update(learner={**two["nested"]["learner"], "popsize": 4},
                         budget={"evaluations": 8})
    gym = {"budget": {"steps": 8000}, "reevaluate": {"final_episodes": 2}}
    family = {"gym": gym, "gym_standard": {**gym, "stopper": {"type": "never"}},
              "twod": twod, "nested": two}
    suite = {"name": "tiny", "base": str(ROOT / "configs/classic/pendulum_gesp.yaml"),
             "seeds": [0], "axes": {"family": {k: v for k, v in family.items()
                                               if only is None or k in only}}}
    path.write_text(yaml.safe_dump(suite, sort_keys=False))
    return path


class _Cluster:
    def __init__(self, base: Path) -> None:
        self.scratch = [base / f"node{i}" for i in range(3)]
        env = [{"GESP_EVO_SCRATCH": str(s)} for s in self.scratch]
        self.cluster = ray_cluster_utils.Cluster(
            initialize_head=True, head_node_args={"num_cpus": 0, "env_vars": env[0]})
        self.workers = {self.scratch[i]: self.cluster.add_node(num_cpus=1, env_vars=env[i])
                        for i in (1, 2)}
        self.cluster.wait_for_nodes()
        self.address = self.cluster.address


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if ray.is_initialized():  # a local instance an earlier test of this worker left running
        ray.shutdown()
    c = _Cluster(tmp_path_factory.mktemp("nodes"))
    yield c
    c.cluster.shutdown()


@pytest.fixture(scope="module")
def suite(tmp_path_factory) -> Path:
    return _tiny_suite(tmp_path_factory.mktemp("suite") / "tiny.yaml")


@pytest.fixture(scope="module")
def _local_run(suite, tmp_path_factory):
    """``compare --jobs 1`` of the suite, in another process while the cluster starts.

    A process, not a thread: in a thread it once aborted the whole test process, when the
    other thread's garbage collection freed a dropped space of its worlds (fixed since, see
    tests/test_modular2d_threads.py); a process also keeps the two off one GIL."""
    out = tmp_path_factory.mktemp("local") / "tiny"
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        yield out, pool.submit(run_suite, suite, out, jobs=1, progress=False)


@pytest.fixture(scope="module")
def local(_local_run) -> Path:
    """What ``compare --jobs 1`` writes."""
    out, running = _local_run
    running.result()
    return out


def _layout(out: Path) -> list[str]:
    """Every file and folder under ``out`` but the suite's writer claim (a local compare's
    directory has one too; what is in it is the writer's, not a result)."""
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.name != SUITE_CLAIM_FILE)


def _assert_same_stores(out: Path, local: Path) -> None:
    """``out`` holds the files ``local`` holds for its cells, and the same results in them."""
    cells = sorted(p.name for p in out.iterdir() if p.is_dir())  # not the writer claim
    assert _layout(out) == [x for x in _layout(local) if x.split(os.sep)[0] in cells]
    for cell in cells:
        assert store_digest(out / cell / "run.db") == store_digest(local / cell / "run.db"), cell


_DRIVER = """
import logging, sys
from gesp_evo.experiment.cluster import ClusterOptions
from gesp_evo.experiment.cluster_node import scratch_dir
from gesp_evo.experiment.suite import run_suite
logging.basicConfig(level=logging.INFO, format="%(message)s")
run_suite(sys.argv[1], sys.argv[2], progress=False,
          cluster=ClusterOptions(sys.argv[3], shared=sys.argv[4] == "shared"))
"""


def _driver(suite: Path, out: Path, address: str, mode: str = "shipped",
            env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", _DRIVER, str(suite), str(out), address, mode],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **(env or {})})


def _finish(proc: subprocess.Popen) -> str:
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-3000:]
    return err


def _meta(db: Path) -> dict:
    conn = sqlite3.connect(db)
    try:
        return {k: json.loads(v) for k, v in conn.execute("SELECT key, value FROM meta")}
    finally:
        conn.close()


def _checkpoint(db: Path) -> int | None:
    try:
        conn = sqlite3.connect(db)
        try:
            return conn.execute("SELECT max(generation) FROM checkpoints").fetchone()[0]
        finally:
            conn.close()
    except sqlite3.Error:
        return None


def _wait_for(what, proc: subprocess.Popen, timeout: float = 60.0):
    """Poll ``what()`` until it is true while the driver runs; its value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        if (got := what()):
            return got
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"the moment never came (driver exit status {proc.wait()})")


@pytest.mark.parametrize("mode", ["shipped", "shared"])
def test_the_driver_ends_with_the_stores_of_a_local_compare(_local_run, cluster, suite, local,
                                                              tmp_path, mode):
    out = tmp_path / "tiny"
    if mode == "shared":  # two cells are enough to show where the stores go
        suite = _tiny_suite(tmp_path / "two.yaml", only=("gym", "twod"))
    # 'auto' finds the cluster through RAY_ADDRESS, as on a SLURM node after 'ray start'
    _finish(_driver(suite, out, "auto", mode, env={"RAY_ADDRESS": cluster.address}))
    _assert_same_stores(out, local)
    # the cells, and the file of the driver's writer claim on the suite directory
    cells = (["gym__seed0", "twod__seed0"] if mode == "shared"
             else [p.name for p in local.iterdir() if p.is_dir()])
    assert sorted(os.listdir(out)) == sorted([*cells, SUITE_CLAIM_FILE])
    key = scratch_dir("node", out.resolve()).name  # this suite's folder on a node's disk
    used = [s for s in cluster.scratch if list(s.glob(f"gesp-evo-cells/*/{key}"))]
    if mode == "shipped":
        assert len(used) >= 2, "the cells ran on one node only"
    else:  # straight to the shared directory: no node wrote a local store
        assert used == []


def _done(out: Path) -> set[str]:
    return {p.parent.name for p in out.glob("*/run.db") if _meta(p).get("status") == "done"}


def test_a_killed_driver_rerun_resumes_and_skips_finished_cells(cluster, suite, local, tmp_path):
    out = tmp_path / "tiny"
    key = scratch_dir("node", out.resolve()).name  # this suite's folder on a node's disk
    proc = _driver(suite, out, cluster.address)

    def mid_suite() -> int | None:  # a cell finished; the nested one shipped a checkpoint and
        done = _done(out)           # runs on: the pid of the worker that runs it
        nested = "nested__seed0"
        if not done or nested in done or _checkpoint(out / nested / "run.db") is None:
            return None
        return next((pid for s in cluster.workers
                     for db in s.glob(f"gesp-evo-cells/*/{key}/{nested}/run.db")
                     if (pid := _claim_pid(db)) is not None), None)

    worker = _wait_for(mid_suite, proc)
    # the nested cell held where its last shipped checkpoint left it (its worker paused, then
    # gone with the driver): otherwise it may finish, and ship, while Ray cleans the dead job up
    os.kill(worker, signal.SIGSTOP)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    os.kill(worker, signal.SIGKILL)  # a worker of this module's own cluster
    finished = {c: _meta(out / c / "run.db") for c in _done(out)}
    assert 0 < len(finished) < 4 and "nested__seed0" not in finished
    err = _finish(_driver(suite, out, cluster.address))
    _assert_same_stores(out, local)
    for cell, meta in finished.items():  # not run again: the same run's start and end
        again = _meta(out / cell / "run.db")
        assert (again["started"], again["finished"]) == (meta["started"], meta["finished"])
    assert "nested__seed0: resumed on node" in err and "after generation" in err, err[-2000:]


@pytest.mark.parametrize("case", ["unreachable", "not_writable", "too_many_cpus"])
def test_bad_input_is_one_line_and_exit_2_before_any_cell(cluster, suite, tmp_path, capfd, case):
    from gesp_evo.cli import main

    out = tmp_path / "out"
    args = ["compare", str(suite), "--quiet"]
    if case == "unreachable":
        args += ["--ray", "127.0.0.1:9", "--out", str(out)]
        expected = "gesp-evo: error: --ray 127.0.0.1:9: no Ray cluster answers there"
    elif case == "not_writable":
        (tmp_path / "file").write_text("")
        out = tmp_path / "file" / "suite"
        args += ["--ray", cluster.address, "--shared-dir", str(out)]
        expected = f"gesp-evo: error: --shared-dir {out}: not writable (Not a directory)"
    else:
        args += ["--ray", cluster.address, "--out", str(out),
                 "--set", "executor.type=process", "--set", "executor.workers=4"]
        expected = (f"gesp-evo: error: gym__seed0: executor.workers = 4 asks for 4 CPUs on one "
                    f"node, but the largest node of the Ray cluster at {cluster.address} has 1")
    assert main(args) == 2
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines[-1].startswith(expected), err
    assert sum(line.startswith("gesp-evo") for line in lines) == 1, err
    assert not list(tmp_path.rglob("run.db"))


def _claim_pid(db: Path) -> int | None:
    """The pid in the writer claim of the store ``db`` once it has a checkpoint (None before)."""
    try:
        meta = _meta(db)
    except sqlite3.Error:
        return None
    return meta["writer"]["pid"] if "writer" in meta and _checkpoint(db) is not None else None


@pytest.mark.parametrize("mode", ["shipped", "shared"])
def test_two_live_attempts_at_one_cell_leave_one_store_and_the_stale_one_says_why(
        cluster, suite, local, tmp_path, mode):
    """Attempt 1 of the 2D cell is paused (SIGSTOP: alive, as on a node Ray declared dead)
    after its first checkpoint; attempt 2 runs the cell to its end meanwhile; attempt 1, let go,
    stops at its next write and writes nothing: one store, the uninterrupted run's."""
    from gesp_evo.experiment.cluster_node import run_cell_task
    from gesp_evo.experiment.cluster_stores import Gatherer
    from gesp_evo.experiment.config import expand_suite, load_suite
    from gesp_evo.experiment.writer import claim_directory

    s, base = load_suite(suite)
    name, labels, _, raw = next(c for c in expand_suite(s, base, str(suite)) if c[0] == "twod__seed0")
    out, shared = (tmp_path / "tiny").resolve(), mode == "shared"
    key = scratch_dir("node", out).name
    ray.init(address=cluster.address, namespace="gesp-evo", log_to_driver=False)
    try:
        with claim_directory(out):
            gatherer = ray.remote(Gatherer).options(num_cpus=0).remote(str(out))
            task = ray.remote(run_cell_task).options(num_cpus=1, max_retries=0)
            args = (name, raw, labels, str(out), shared, gatherer, (socket.gethostname(), os.getpid()))
            first = task.remote(*args)
            live = [out / name / "run.db"] if shared else [
                db for s in cluster.workers for db in s.glob(f"gesp-evo-cells/*/{key}/{name}/run.db")]
            end = time.monotonic() + 60
            while (pid := next((p for db in live if (p := _claim_pid(db))), None)) is None:
                assert time.monotonic() < end, "attempt 1 never checkpointed"
                time.sleep(0.05)
                live = live if shared else [db for s in cluster.workers for db in
                                            s.glob(f"gesp-evo-cells/*/{key}/{name}/run.db")]
            os.kill(pid, signal.SIGSTOP)
            try:
                second = ray.get(task.remote(*args), timeout=120)
            finally:
                os.kill(pid, signal.SIGCONT)
            stale = ray.get(first, timeout=120)
            events = ray.get(gatherer.state.remote())[2]
    finally:
        ray.shutdown()
    steps = _meta(out / name / "run.db")["steps"]
    assert not second.stale and f" evaluations, {steps} steps, best " in second.summary, second
    assert stale.stale and stale.summary.startswith("attempt 1 stopped: "), stale
    *refusals, stop = [e for e in events if "attempt 1" in e]
    assert stop == (f"{name}: attempt 1 on node {stale.node[:8]} stopped, writing nothing more: "
                    f"{stale.summary.removeprefix('attempt 1 stopped: ')}"), events
    assert all(e.startswith(f"{name}: refused a store shipped by stale attempt 1 on node "
                            f"{stale.node[:8]} (attempt 2 runs") for e in refusals), events
    assert _meta(out / name / "run.db")["status"] == "done"
    assert store_digest(out / name / "run.db") == store_digest(local / name / "run.db")


def _alive_nodes_here() -> dict[str, bool]:
    """Node id -> alive, through this process's connection to the cluster."""
    return {n["NodeID"]: bool(n["Alive"]) for n in ray.nodes()}


def _node_without(directory: Path, address: str, scratch: Path) -> subprocess.Popen:
    """A 1-CPU Ray node joining the cluster at ``address`` from a mount namespace of its own,
    in which an empty tmpfs hides ``directory``: a node where the shared filesystem is not
    mounted, so the suite directory it sees is another, empty one."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        missing("hiding the shared directory from one node needs root and unshare (util-linux)")
    script = (f"mount -t tmpfs none {shlex.quote(str(directory))} && exec "
              f"{shlex.quote(str(Path(sys.executable).parent / 'ray'))} start "
              f"--address={address} --num-cpus=1 --block")
    return subprocess.Popen(["unshare", "-m", "--propagation", "private", "sh", "-c", script],
                            env={**os.environ, "GESP_EVO_SCRATCH": str(scratch)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_a_node_without_the_shared_directory_fails_its_cell_in_one_line_and_it_runs_elsewhere(
        cluster, local, tmp_path):
    out = (tmp_path / "tiny").resolve()
    out.mkdir()
    suite = _tiny_suite(tmp_path / "gym.yaml", only=("gym", "gym_standard"))  # seconds
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    ray.init(address=cluster.address, namespace="gesp-evo", log_to_driver=False)
    try:
        good = [n["NodeID"] for n in ray.nodes() if n["Alive"] and n["Resources"].get("CPU")]
        bad = _node_without(out, cluster.address, tmp_path / "bad-node")
        try:
            end = time.monotonic() + 60
            while (new := [n for n, a in _alive_nodes_here().items() if a and n not in good
                           and n != ray.get_runtime_context().get_node_id()]) == []:
                assert bad.poll() is None and time.monotonic() < end, "the node never joined"
                time.sleep(0.2)
            # the good nodes busy for a while, so that the first cell can only go to the new one
            hold = ray.remote(num_cpus=1)(lambda seconds: time.sleep(seconds))  # a lambda: by value
            busy = [hold.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n, soft=False))
                    .remote(8) for n in good]
            err = _finish(_driver(suite, out, cluster.address, "shared"))
        finally:
            bad.terminate()
            bad.wait(timeout=60)
        ray.get(busy)
        end = time.monotonic() + 60
        while _alive_nodes_here().get(new[0]):  # gone, before the next test counts on its nodes
            assert time.monotonic() < end, "the node without the directory outlived its process"
            time.sleep(0.5)
    finally:
        ray.shutdown()
    failed = [line for line in err.splitlines() if f"failed on node {new[0][:8]}: " in line]
    assert failed and all(line.endswith(
        f"--shared-dir {out}: this node sees a directory there that is not the driver's (no "
        "claim of the driver in it): is the shared filesystem mounted here?") for line in failed), err
    _assert_same_stores(out, local)


def test_a_node_lost_mid_cell_is_rescheduled_from_its_last_shipped_checkpoint(
        cluster, suite, local, tmp_path):
    out = tmp_path / "tiny"
    proc = _driver(suite, out, cluster.address)

    key = scratch_dir("node", out.resolve()).name  # this run's folder on a node's disk: an
    # earlier test's killed driver left its cells' stores on the nodes, under other folders

    def running_on_a_worker() -> Path | None:  # a long cell, shipped a checkpoint, on a worker
        for scratch in cluster.workers:
            for db in scratch.glob(f"gesp-evo-cells/*/{key}/*/run.db"):
                cell = db.parent.name
                if (cell.startswith(("twod", "nested")) and (out / cell / "run.db").is_file()
                        and _checkpoint(out / cell / "run.db") is not None
                        and _meta(out / cell / "run.db").get("status") != "done"):
                    return scratch
        return None

    scratch = _wait_for(running_on_a_worker, proc)
    cluster.cluster.remove_node(cluster.workers.pop(scratch))
    err = _finish(proc)
    _assert_same_stores(out, local)
    assert "rescheduled on node" in err and "after generation" in err, err[-2000:]


@pytest.mark.parametrize(("extra", "expected"), [
    (["--shared-dir", "x"], "--shared-dir needs --ray ADDRESS"),
    (["--ray", "auto", "--shared-dir", "x", "--out", "y"],
     "--shared-dir is the suite directory: give it or --out, not both"),
    (["--ray", "auto", "--jobs", "2"], "--jobs runs cells as local processes; with --ray"),
    (["--ray", "ray://head:10001"], "--ray ray://head:10001: Ray Client addresses are not"),
    (["--ray", "head"], "--ray head: not a Ray address (auto or HOST:PORT)"),
])
def test_flags_that_do_not_go_together(suite, tmp_path, capfd, monkeypatch, extra, expected):
    from gesp_evo.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["compare", str(suite), "--quiet", *extra]) == 2
    lines = capfd.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"gesp-evo: error: {expected}"), lines
    assert not list(tmp_path.rglob("run.db"))


def test_the_display_counts_cells_per_node():
    from gesp_evo.experiment.cluster_progress import render

    running = {"b": "n2" * 8, "c": "n1" * 8}
    done = {"a": "n1" * 8}
    names = {"n1" * 8: "10.0.0.1 n1n1n1n1", "n2" * 8: "10.0.0.2 n2n2n2n2"}
    assert render("grid", 6, 1, running, done, names) == (
        "grid: 2 done, 2 running, 2 queued (of 6)\n"
        "  node 10.0.0.1 n1n1n1n1: 1 done; running: c\n"
        "  node 10.0.0.2 n2n2n2n2: 0 done; running: b")
