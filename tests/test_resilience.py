"""Nothing lost, nothing trusted blindly (issue 12): runs killed anywhere resume to the store an
uninterrupted run writes, in every world; faults in a candidate and dead workers are failed
evaluations, not dead runs; a crafted checkpoint cannot run code; env_kwargs mistakes are
one-line config errors.

The kill tests fork the test process (every module already imported, so a child starts in
milliseconds) and SIGKILL the child: at chosen evaluations through the test-only fault hook
(``gesp_evo.experiment.faults``: inside the first generation, and inside a generation after
one written without a checkpoint) and at random moments from a seeded Generator.
"""

from __future__ import annotations

import base64
import copy
import json
import multiprocessing as mp
import os
import pickle
import signal
import sqlite3
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import gesp_evo.environments.arena.env  # noqa: F401  (imported once here, so that forked
import gesp_evo.environments.modular2d.env  # noqa: F401  children start at once)
import gesp_evo.evolvers.cmaes  # noqa: F401
import gesp_evo.evolvers.nipes  # noqa: F401
from gesp_evo.cli import main
from gesp_evo.experiment.config import validate_experiment
from gesp_evo.experiment.faults import ENV_VAR
from gesp_evo.experiment.problems import clear_problems
from gesp_evo.experiment.runner import eval_seed, run_experiment
from gesp_evo.experiment.store import Store
from tests.classic_runs import GYM
from tests.store_dumps import resolved_rows as dump

MODULAR2D: dict[str, Any] = {
    "name": "kill_2d", "seed": 2,
    "task": {"type": "modular2d", "terrain": "rough_seed4", "t_max": 60, "reeval_t_max": 60,
             "genome": {"type": "lsystem"}},
    "learner": {"type": "generational", "population": 6, "tournament": 2},
    "stopper": {"type": "gesp", "t_grace": 15, "rule": "paper"},
    "stopper_sync": 1,
    "budget": {"generations": 6},
    "reevaluate": {"each_generation": True},
    "output": {"checkpoint_every": 2},
}
ARENA: dict[str, Any] = {
    "name": "kill_arena", "seed": 0,
    "task": {"type": "arena", "arena": "obstacles", "t_max": 30, "controller": "elman"},
    "learner": {"type": "nipes", "sigma0": 1.0, "popsize": 6},
    "stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
    "budget": {"generations": 4},
    "reevaluate": {"final_episodes": 1},
    "output": {"checkpoint_every": 2},
}
WORLDS = {"gym": GYM, "modular2d": MODULAR2D, "arena": ARENA}


def _child(data: dict[str, Any], out: str, resume: bool, faults: dict[str, Any] | None) -> None:
    if faults:
        os.environ[ENV_VAR] = json.dumps(faults)
    else:
        os.environ.pop(ENV_VAR, None)
    cfg = validate_experiment(data, "test")
    run_experiment(cfg, data, out, progress=False, resume=resume)


def run_child(data: dict[str, Any], out: Path, *, resume: bool = False,
              faults: dict[str, Any] | None = None, kill_after: float | None = None) -> int:
    """Run (or resume) in a forked child; SIGKILL it after ``kill_after`` seconds if it is
    still running. Returns the child's exit code (-9 when killed)."""
    clear_problems()  # no live simulator crosses the fork
    p = mp.get_context("fork").Process(target=_child, args=(data, str(out), resume, faults))
    p.start()
    p.join(kill_after if kill_after is not None else 120)
    if p.is_alive():
        os.kill(p.pid, signal.SIGKILL)
        p.join()
    return int(p.exitcode)


def status(out: Path) -> tuple[str, int, int | None]:
    s = Store.open(out)
    try:
        ck = s.last_checkpoint()
        return (s.meta()["status"], len(s.evaluations()["idx"]),
                None if ck is None else ck[0])
    finally:
        s.close()


@pytest.mark.parametrize("world", list(WORLDS))
def test_sigkill_anywhere_then_resume_gives_the_uninterrupted_store(world, tmp_path):
    data = WORLDS[world]
    t0 = time.perf_counter()
    assert run_child(data, tmp_path / "ref") == 0
    t_ref = time.perf_counter() - t0
    ref = dump(tmp_path / "ref" / "run.db")
    assert len(ref["evaluations"]) == 6 * data["budget"]["generations"]
    assert ref["best"] and status(tmp_path / "ref")[0] == "done"

    out = tmp_path / "cut"
    once = tmp_path / "once"
    once.mkdir()
    seed = data["seed"]
    # 1. killed inside the first generation: no checkpoint yet, resume starts over in place
    faults = {"kill_seeds": [eval_seed(seed, 0, 2), eval_seed(seed, 3, 1)], "once_dir": str(once)}
    assert run_child(data, out, faults=faults) == -signal.SIGKILL
    assert status(out) == ("running", 0, None)
    # 2. resumed, killed inside generation 3: generation 2 was written without a checkpoint
    #    (checkpoint_every 2), so the next resume drops it and runs it again
    assert run_child(data, out, resume=True, faults=faults) == -signal.SIGKILL
    assert status(out) == ("running", 18, 1)
    # 3. random moments, then a resume left to finish
    rng = np.random.default_rng(12)
    for _ in range(2):
        if status(out)[0] == "done":
            break
        run_child(data, out, resume=True, kill_after=float(rng.uniform(0.05, 0.9)) * t_ref)
        dump(out / "run.db")  # sound, and no orphan row, after every kill
    if status(out)[0] != "done":
        assert run_child(data, out, resume=True) == 0
    assert status(out)[0] == "done"
    assert dump(out / "run.db") == ref


@pytest.mark.parametrize("world", list(WORLDS))
def test_an_evaluation_that_raises_is_a_failed_evaluation_and_the_run_goes_on(world, tmp_path,
                                                                              monkeypatch):
    data = copy.deepcopy(WORLDS[world])
    data["budget"] = {"generations": 2}
    bad = [(0, 1), (1, 4)]
    monkeypatch.setenv(ENV_VAR, json.dumps(
        {"raise_seeds": [eval_seed(data["seed"], g, i) for g, i in bad]}))
    cfg = validate_experiment(data, "test")
    summary = run_experiment(cfg, data, tmp_path / "run", progress=False)
    assert summary.evaluations == 12
    s = Store.open(tmp_path / "run")
    try:
        ev = s.evaluations()
        assert s.meta()["status"] == "done"
    finally:
        s.close()
    failed = [(int(g), int(i)) for g, i, o in zip(ev["generation"], ev["idx"], ev["outcome"],
                                                  strict=True) if o == "failed"]
    assert failed == bad
    for k in np.flatnonzero(ev["outcome"] == "failed"):
        assert ev["error"][k].startswith("InjectedFault: injected fault")
        assert ev["steps"][k] == 0 and not ev["eligible"][k]
    assert all(e is None for e in ev["error"][ev["outcome"] != "failed"])


def test_a_run_where_every_evaluation_fails_ends_cleanly(tmp_path, monkeypatch, capsys):
    data = copy.deepcopy(GYM)
    data["budget"] = {"steps": 10_000}  # failures simulate no step: this budget is never spent
    (tmp_path / "exp.json").write_text(json.dumps(data))
    monkeypatch.setenv(ENV_VAR, json.dumps({"raise_every": 1}))
    assert main(["run", str(tmp_path / "exp.json"), "--out", str(tmp_path / "run"),
                 "--quiet"]) == 0
    assert "every evaluation failed in 3 generations in a row" in capsys.readouterr().out
    s = Store.open(tmp_path / "run")
    try:
        ev, meta = s.evaluations(), s.meta()
        assert s.best_genome() is None
    finally:
        s.close()
    assert meta["status"] == "done" and meta["stop_reason"]
    assert len(ev["idx"]) == 18 and set(ev["outcome"]) == {"failed"}


def test_a_speculative_run_survives_a_dead_worker_with_the_serial_store(tmp_path, monkeypatch):
    """The ``submit`` path (speculative sequential GESP) retries a task whose worker died and
    still writes exactly the serial ``stopper_sync: 1`` store."""
    data = copy.deepcopy(GYM)
    data.update(budget={"generations": 3}, reevaluate={}, stopper_sync=1)
    cfg = validate_experiment(data, "test")
    run_experiment(cfg, data, tmp_path / "serial", progress=False)
    once = tmp_path / "once"
    once.mkdir()
    killed = [eval_seed(data["seed"], 0, 4), eval_seed(data["seed"], 2, 1)]
    monkeypatch.setenv(ENV_VAR, json.dumps({"kill_seeds": killed, "once_dir": str(once)}))
    data["executor"] = {"type": "process", "workers": 2, "speculative": True}
    cfg = validate_experiment(data, "test")
    run_experiment(cfg, data, tmp_path / "spec", progress=False)
    assert all((once / f"killed-{s}").exists() for s in killed)
    assert dump(tmp_path / "spec" / "run.db") == dump(tmp_path / "serial" / "run.db")


@pytest.mark.parametrize("interrupt_at, says", [
    (3, "it had no checkpoint yet: 'gesp-evo resume {out}' restarts it from the start "
     "in the same directory"),
    (6 * 3 + 2, "'gesp-evo resume {out}' continues it after generation 1 (its last checkpoint)"),
])
def test_ctrl_c_says_what_resume_will_do_and_resume_does_it(interrupt_at, says, tmp_path,
                                                            monkeypatch, capsys):
    from gesp_evo.experiment.problems import GymProblem

    (tmp_path / "exp.json").write_text(json.dumps(GYM))
    out = tmp_path / "run"
    real = GymProblem.evaluate
    calls = [0]

    def evaluate(self: Any, *args: Any, **kwargs: Any) -> Any:
        calls[0] += 1
        if calls[0] == interrupt_at:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    monkeypatch.setattr(GymProblem, "evaluate", evaluate)
    assert main(["run", str(tmp_path / "exp.json"), "--out", str(out), "--quiet"]) == 130
    assert capsys.readouterr().err.strip() == "gesp-evo: interrupted; " + says.format(out=out)
    monkeypatch.setattr(GymProblem, "evaluate", real)
    assert main(["resume", str(out), "--quiet"]) == 0
    assert status(out)[:2] == ("done", 6 * GYM["budget"]["generations"])


class _Exploit:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, ...]:
        return (os.system, (f"touch {self.marker}",))


def _run_interrupted_after_generation_0(tmp_path: Path) -> tuple[dict, Path]:
    """A finished one-generation run whose store says it was interrupted after generation 0 of
    2 (so ``resume`` has a checkpoint to load); returns its config and directory."""
    data = copy.deepcopy(GYM)
    data["budget"] = {"generations": 2}
    data["output"] = {"checkpoint_every": 1}
    (tmp_path / "exp.json").write_text(json.dumps(data))
    out = tmp_path / "run"
    assert main(["run", str(tmp_path / "exp.json"), "--out", str(out), "--quiet",
                 "--set", "budget.generations=1"]) == 0
    conn = sqlite3.connect(out / "run.db")
    with conn:
        conn.execute("UPDATE meta SET value = ? WHERE key = 'status'", (json.dumps("running"),))
        conn.execute("UPDATE meta SET value = ? WHERE key = 'raw_config'", (json.dumps(data),))
    conn.close()
    return data, out


def test_a_checkpoint_holding_a_malicious_pickle_is_refused_and_nothing_runs(tmp_path, capsys):
    data, out = _run_interrupted_after_generation_0(tmp_path)
    marker = tmp_path / "pwned"
    honest = tmp_path / "honest"
    honest.mkdir()
    (honest / "run.db").write_bytes((out / "run.db").read_bytes())
    assert main(["resume", str(honest), "--quiet"]) == 0  # the untampered copy resumes
    assert status(honest)[:2] == ("done", 12)

    conn = sqlite3.connect(out / "run.db")
    gen, text = conn.execute("SELECT generation, state FROM checkpoints").fetchone()
    state = json.loads(text)
    state["learner"]["es"] = base64.b64encode(pickle.dumps(_Exploit(marker))).decode("ascii")
    with conn:
        conn.execute("UPDATE checkpoints SET state = ? WHERE generation = ?",
                     (json.dumps(state), gen))
    conn.close()
    capsys.readouterr()
    assert main(["resume", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "checkpoint" in err and "system" in err and "refusing" in err
    assert not marker.exists()
    assert status(out)[1:] == (6, 0)  # nothing evaluated, nothing dropped


def test_a_checkpoint_row_that_is_not_json_is_a_one_line_store_error(tmp_path, capsys):
    _, out = _run_interrupted_after_generation_0(tmp_path)
    conn = sqlite3.connect(out / "run.db")
    with conn:  # the checkpoint row damaged
        (gen,) = conn.execute("SELECT generation FROM checkpoints").fetchone()
        conn.execute("UPDATE checkpoints SET state = ? WHERE generation = ?", ("{not json", gen))
    conn.close()
    capsys.readouterr()
    assert main(["resume", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == (f"gesp-evo: error: {out / 'run.db'}: the checkpoint of generation {gen} is not "
                   "JSON (Expecting property name enclosed in double quotes, line 1)\n")
    conn = sqlite3.connect(out / "run.db")
    assert conn.execute("SELECT COUNT(*) FROM evaluations").fetchone() == (6,)  # nothing ran
    conn.close()


@pytest.mark.parametrize("world, kwargs", [
    ("gym", {"bogus": 1}), ("gym", {"g": "heavy"}),
    ("modular2d", {"bogus": 1}), ("modular2d", {"iterations": "many"}),
    ("arena", {"bogus": 1}),
])
def test_bad_env_kwargs_are_one_line_config_errors(world, kwargs, tmp_path, capsys):
    data = copy.deepcopy(WORLDS[world])
    data["task"]["env_kwargs"] = kwargs
    (tmp_path / "exp.json").write_text(json.dumps(data))
    assert main(["run", str(tmp_path / "exp.json"), "--out", str(tmp_path / "run"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("gesp-evo: error: task.env_kwargs")
    assert not (tmp_path / "run" / "run.db").exists()


def test_random_starts_false_starts_every_evaluation_from_one_state():
    from gesp_evo.experiment.config import GymTask
    from gesp_evo.experiment.problems import GymProblem

    task = {"type": "gym", "env_id": "Pendulum-v1", "t_max": 50, "policy": {"type": "linear"}}
    x = np.full(4, 0.3)
    fixed = GymProblem(GymTask.model_validate({**task, "random_starts": False}))
    assert fixed.evaluate(x, None, 1).fitness == fixed.evaluate(x, None, 2).fitness
    free = GymProblem(GymTask.model_validate({**task, "random_starts": True}))
    assert free.evaluate(x, None, 1).fitness != free.evaluate(x, None, 2).fitness
