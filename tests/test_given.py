"""What a run was given from Python is recorded and rebuilt at resume (gesp_evo/experiment/given.py).

A stopper passed to ``run_experiment`` (examples/custom_stopper.py's Plateau) or a body stopper
passed to a nested run is stored as its import path and constructor arguments; a run killed
after a checkpoint and resumed with ``gesp-evo resume`` writes the store an uninterrupted run
writes, under the same rule. A class defined in ``__main__`` cannot be rebuilt: the resume is
refused in one line naming the Python call, and the store is left as it was.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from gesp_evo.cli import main
from gesp_evo.experiment import load_experiment, run_experiment
from gesp_evo.experiment.faults import ENV_VAR
from gesp_evo.experiment.given import describe, rebuild
from gesp_evo.experiment.seeds import eval_seed
from gesp_evo.stopping import GESP, AnyOf, Stopper
from gesp_evo.stopping.body import NoGain
from tests.store_dumps import resolved_rows as dump

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "custom_stopper.py"


def _example(out: Path, cwd: Path, faults: dict[str, Any] | None = None) -> int:
    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    if faults is not None:
        env[ENV_VAR] = json.dumps(faults)
    r = subprocess.run([sys.executable, str(EXAMPLE), "--steps", "50000", "--out", str(out)],
                       cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    return r.returncode


def _resume(out: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gesp_evo.cli", "resume", str(out), "--quiet"],
                          cwd=cwd, capture_output=True, text=True, timeout=600)


def _stopped_in(db: Path, generations: range) -> int:
    conn = sqlite3.connect(db)
    try:
        return conn.execute(
            "SELECT COUNT(*) FROM evaluations WHERE outcome = 'stopped' AND generation BETWEEN "
            "? AND ?", (generations.start, generations.stop - 1)).fetchone()[0]
    finally:
        conn.close()


def test_the_custom_stopper_example_killed_then_resumed_gives_the_uninterrupted_store(tmp_path):
    cwd = tmp_path / "elsewhere"  # resume from a directory that does not hold the example
    cwd.mkdir()
    assert _example(tmp_path / "whole", cwd) == 0
    # the example's seed is the config's (2); generation 2's fifth evaluation kills the run
    faults = {"kill_seeds": [eval_seed(2, 2, 4)]}
    assert _example(tmp_path / "cut", cwd, faults) == -signal.SIGKILL
    meta = json.loads(sqlite3.connect(tmp_path / "cut" / "run.db").execute(
        "SELECT value FROM meta WHERE key = 'given'").fetchone()[0])
    assert meta == {"stopper": {"object": "plateau:Plateau", "args": [],
                                "kwargs": {"patience": 400},
                                "sys_path": str(ROOT / "examples")}}
    r = _resume(tmp_path / "cut", cwd)
    assert r.returncode == 0, r.stderr
    assert dump(tmp_path / "cut" / "run.db") == dump(tmp_path / "whole" / "run.db")
    # the resumed generations stopped under Plateau (Standard, the config's rule, never stops)
    assert _stopped_in(tmp_path / "cut" / "run.db", range(2, 100)) > 0


def _nested_config() -> tuple[Any, dict[str, Any]]:
    return load_experiment(ROOT / "configs" / "nested" / "lsystem_gesp_two_level.yaml", {
        "budget.generations": 4, "budget.steps": None, "learner.mu": 2, "learner.lambda": 3,
        "nested.budget.evaluations": 6, "nested.learner.popsize": 3, "task.t_max": 300,
        "reevaluate.final_episodes": 0, "nested.body_stopper": None, "stopper_sync": None})


def _killed_after(generation: int) -> None:
    """This (child) process SIGKILLs itself right after it has written ``generation``."""
    from gesp_evo.experiment.store import Store

    real = Store.write_generation

    def write(self: Any, gen: int, *args: Any, **kwargs: Any) -> None:
        real(self, gen, *args, **kwargs)
        if gen == generation:
            os.kill(os.getpid(), signal.SIGKILL)

    Store.write_generation = write  # type: ignore[method-assign]


def _body_child(out: str, kill_after: int | None) -> None:
    if kill_after is not None:
        _killed_after(kill_after)
    cfg, _ = _nested_config()
    run_experiment(cfg, out, progress=False, body_stopper=NoGain(ratio=0.5, grace=2))


def _fork(out: Path, kill_after: int | None) -> int:
    p = mp.get_context("fork").Process(target=_body_child, args=(str(out), kill_after))
    p.start()
    p.join(600)
    return int(p.exitcode or 0)


def test_a_body_stopper_given_to_a_nested_run_is_rebuilt_at_resume(tmp_path):
    assert _fork(tmp_path / "whole", None) == 0
    assert _fork(tmp_path / "cut", 1) == -signal.SIGKILL
    assert main(["resume", str(tmp_path / "cut"), "--quiet"]) == 0
    assert dump(tmp_path / "cut" / "run.db") == dump(tmp_path / "whole" / "run.db")
    conn = sqlite3.connect(tmp_path / "cut" / "run.db")
    label = json.loads(conn.execute("SELECT value FROM meta WHERE key = 'stopper_label'")
                       .fetchone()[0])
    conn.close()
    assert label == "gesp+body_no_gain"
    assert _stopped_in(tmp_path / "cut" / "run.db", range(2, 100)) > 0  # bodies NoGain halted


_MAIN_SCRIPT = '''
import sys
from gesp_evo.experiment import validate_experiment, run_experiment
from gesp_evo.stopping import Stopper

class Never(Stopper):
    name = "mine"

cfg = validate_experiment({
    "task": {"type": "gym", "env_id": "CartPole-v1", "t_max": 20},
    "learner": {"type": "cmaes", "popsize": 4}, "budget": {"generations": 2}}, "script")
run_experiment(cfg, sys.argv[1], progress=False, stopper=Never())
'''


def test_a_class_in_main_is_refused_at_resume_in_one_line_and_the_store_is_untouched(
        tmp_path, capsys):
    (tmp_path / "script.py").write_text(_MAIN_SCRIPT)
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, str(tmp_path / "script.py"), str(out)], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    conn = sqlite3.connect(out / "run.db")
    with conn:  # as if it had been killed after its first generation
        conn.execute("UPDATE meta SET value = ? WHERE key = 'status'", (json.dumps("running"),))
    conn.close()
    before = dump(out / "run.db")
    assert main(["resume", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == (f"gesp-evo: error: {out}: the run was given stopper=Never(...) from Python, "
                   "which cannot be rebuilt (Never is defined in __main__); resume it from "
                   "Python with the same object: run_experiment(..., resume=True, "
                   "stopper=Never(...))\n")
    assert dump(out / "run.db") == before
    status = sqlite3.connect(out / "run.db").execute(
        "SELECT value FROM meta WHERE key = 'status'").fetchone()[0]
    assert json.loads(status) == "running"
    # the call the message names resumes it: the same class, given again from Python
    (tmp_path / "again.py").write_text(_MAIN_SCRIPT.replace(
        "run_experiment(cfg, sys.argv[1], progress=False, stopper=Never())",
        "run_experiment(None, sys.argv[1], progress=False, resume=True, stopper=Never())"))
    r = subprocess.run([sys.executable, str(tmp_path / "again.py"), str(out)], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    status = sqlite3.connect(out / "run.db").execute(
        "SELECT value FROM meta WHERE key = 'status'").fetchone()[0]
    assert json.loads(status) == "done"


def test_nested_objects_are_recorded_and_arguments_that_are_not_data_are_refused():
    s = AnyOf(GESP(100, 10, rule="paper"), NoGain(ratio=0.25))
    record = describe(s)
    assert record["args"][1] == {"object": "gesp_evo.stopping.body:NoGain", "args": [],
                                 "kwargs": {"ratio": 0.25},
                                 "sys_path": record["args"][1]["sys_path"]}
    again = rebuild(json.loads(json.dumps(record)), "stopper", "out")
    assert [type(c).__name__ for c in again.stoppers] == ["GESP", "NoGain"]
    assert again.stoppers[1].ratio == 0.25
    assert describe(_Holder(float("nan")))["refused"] == "argument 0 is nan, not JSON data"
    import numpy as np

    assert describe(_Holder((np.int64(3), np.float32(0.5))))["args"] == [[3, 0.5]]
    assert describe(_Holder({1, 2}))["refused"] == "argument 0 is a set, not JSON data"


class _Holder(Stopper):
    def __init__(self, thing: Any) -> None:
        super().__init__()
        self.thing = thing


def test_resuming_with_another_rule_is_refused():
    from gesp_evo.errors import ConfigError
    from gesp_evo.experiment.given import resolve

    recorded = {"body_stopper": describe(NoGain(ratio=0.5))}
    with pytest.raises(ConfigError, match=r"given body_stopper=NoGain\(ratio=0.5\); resuming it "
                       r"with NoGain\(ratio=0.25\) would put two rules in one store"):
        resolve(recorded, {"body_stopper": NoGain(ratio=0.25)}, "out")
    with pytest.raises(ConfigError, match="ran under its config's stopper"):
        resolve({}, {"stopper": NoGain()}, "out")
    assert resolve(recorded, {}, "out")["body_stopper"].ratio == 0.5


class RandomSearch:
    """A learner of the test's own, given from Python as a partial: Gaussian samples around the
    best so far."""

    def __init__(self, n_params: int, rng: Any, *, popsize: int = 4, sigma: float = 0.5) -> None:
        import numpy as np

        self.np, self.n, self.rng, self.popsize, self.sigma = np, n_params, rng, popsize, sigma
        self._asked: list[Any] | None = None
        self._best: tuple[Any, float] | None = None

    done = False

    @property
    def best(self) -> tuple[Any, float] | None:
        return self._best

    def ask(self) -> list[Any]:
        if self._asked is None:
            centre = self.np.zeros(self.n) if self._best is None else self._best[0]
            self._asked = [centre + self.sigma * self.rng.standard_normal(self.n)
                           for _ in range(self.popsize)]
        return self._asked

    def tell(self, candidates: Any, evaluations: Any) -> None:
        for x, ev in zip(candidates, evaluations, strict=True):
            if ev.eligible and (self._best is None or ev.fitness > self._best[1]):
                self._best = (x, float(ev.fitness))
        self._asked = None

    def state_dict(self) -> dict[str, Any]:
        best = None if self._best is None else [self._best[0].tolist(), self._best[1]]
        return {"rng": self.rng.bit_generator.state, "best": best}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]
        best = state["best"]
        self._best = None if best is None else (self.np.asarray(best[0]), best[1])


_GYM = {"name": "given_learner", "seed": 4,
        "task": {"type": "gym", "env_id": "Pendulum-v1", "t_max": 40},
        "learner": {"type": "cmaes", "popsize": 4},
        "stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"}, "budget": {"generations": 4}}


def _learner_child(out: str, kill_after: int | None) -> None:
    import functools

    from gesp_evo.experiment import validate_experiment

    if kill_after is not None:
        _killed_after(kill_after)
    run_experiment(validate_experiment(_GYM, "gym"), out, progress=False,
                   learner=functools.partial(RandomSearch, popsize=3))


def test_a_learner_given_from_python_is_recorded_and_rebuilt_at_resume(tmp_path):
    for name, kill in (("whole", None), ("cut", 1)):
        p = mp.get_context("fork").Process(target=_learner_child, args=(str(tmp_path / name), kill))
        p.start()
        p.join(300)
        assert p.exitcode == (0 if kill is None else -signal.SIGKILL)
    given = json.loads(sqlite3.connect(tmp_path / "cut" / "run.db").execute(
        "SELECT value FROM meta WHERE key = 'given'").fetchone()[0])
    assert {k: v for k, v in given["learner"].items() if k != "sys_path"} == {
        "object": "tests.test_given:RandomSearch", "factory": True, "args": [],
        "kwargs": {"popsize": 3}}
    assert main(["resume", str(tmp_path / "cut"), "--quiet"]) == 0
    whole = dump(tmp_path / "whole" / "run.db")
    assert dump(tmp_path / "cut" / "run.db") == whole
    assert len(whole["evaluations"]) == 4 * 3  # popsize 3: the partial's, not the config's 4


@pytest.mark.parametrize(("key", "record", "why"), [
    ("stopper", {"object": "os:system", "args": ["touch {marker}"]},
     "os:system is not a gesp_evo.stopping.Stopper class"),
    ("stopper", {"object": "subprocess:Popen", "args": [["touch", "{marker}"]]},
     "subprocess:Popen is not a gesp_evo.stopping.Stopper class"),
    ("stopper", {"object": "gesp_evo.stopping:AnyOf",
                 "args": [{"object": "subprocess:Popen", "args": [["touch", "{marker}"]]}]},
     "subprocess:Popen is not a gesp_evo.stopping.Stopper class"),
    ("learner", {"object": "subprocess:Popen", "factory": True,
                 "args": [["touch", "{marker}"]]},
     "subprocess:Popen is not a learner class (ask, tell, state_dict, load_state_dict)"),
], ids=["function", "class", "nested", "learner"])
def test_a_crafted_record_cannot_make_resume_call_anything_else(tmp_path, key, record, why):
    """A store may come from someone else: its record names the class, and only a class of
    the record's kind is ever called."""
    from gesp_evo.errors import ConfigError

    marker = tmp_path / "ran"
    crafted = json.loads(json.dumps(record).replace("{marker}", str(marker)))
    with pytest.raises(ConfigError) as err:
        rebuild(crafted, key, "out")
    assert f"which cannot be rebuilt ({why})" in str(err.value), err.value
    assert "\n" not in str(err.value)
    assert not marker.exists()  # nothing ran
