"""The experiment platform end to end on classic control: configs, CLI errors, store, resume,
determinism across executors, report."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from gesp_evo.cli import main
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store

ROOT = Path(__file__).resolve().parents[1]
PENDULUM = ROOT / "configs" / "classic" / "pendulum_gesp.yaml"


def small(tmp_path: Path, **over) -> Path:
    data = yaml.safe_load(PENDULUM.read_text())
    data["budget"] = {"steps": 6000}
    data["reevaluate"] = {"final_episodes": 2}
    for k, v in over.items():
        data[k] = v
    p = tmp_path / "exp.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def table(db: Path) -> dict[str, np.ndarray]:
    s = Store.open(db)
    try:
        return s.evaluations()
    finally:
        s.close()


def test_run_writes_a_store_with_stops_references_and_reevaluations(tmp_path, capsys):
    assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    assert "run.db" in capsys.readouterr().out
    s = Store.open(tmp_path / "run")
    ev = s.evaluations()
    assert ev["cum_steps"][-1] >= 6000
    assert np.array_equal(np.cumsum(ev["steps"]), ev["cum_steps"])
    stopped = ev["outcome"] == "stopped"
    assert stopped.any() and not ev["eligible"][stopped].any()
    assert all(ev["steps"][stopped] > 40)  # never at or before t_grace = 0.2 * 200
    assert len(s.references()) >= 1 and s.best_genome() is not None
    assert len(s.reevaluations("final")) == 2
    assert s.meta()["status"] == "done"
    s.close()


def test_same_seed_same_store_across_executors(tmp_path):
    cfg_path = small(tmp_path)
    runs = []
    for name, over in [("a", {}), ("b", {}),
                       ("c", {"executor.type": "process", "executor.workers": 2})]:
        cfg, raw = load_experiment(cfg_path, over)
        run_experiment(cfg, raw, tmp_path / name, progress=False)
        runs.append(table(tmp_path / name / "run.db"))
    for other in runs[1:]:
        for col in ("fitness", "steps", "outcome", "eligible"):
            assert np.array_equal(runs[0][col], other[col]), col
    cfg, raw = load_experiment(cfg_path, {"seed": 1})
    run_experiment(cfg, raw, tmp_path / "d", progress=False)
    assert not np.array_equal(table(tmp_path / "d" / "run.db")["fitness"][:20],
                              runs[0]["fitness"][:20])


def test_resume_continues_identically(tmp_path):
    cfg_path = small(tmp_path)
    cfg, raw = load_experiment(cfg_path)
    run_experiment(cfg, raw, tmp_path / "full", progress=False)
    # a run cut after 3000 steps, then resumed with the full budget, matches the full run
    short, raw_s = load_experiment(cfg_path, {"budget.steps": 3000})
    run_experiment(short, raw_s, tmp_path / "cut", progress=False)
    run_experiment(cfg, raw, tmp_path / "cut", progress=False, resume=True)
    a, b = table(tmp_path / "full" / "run.db"), table(tmp_path / "cut" / "run.db")
    for col in ("fitness", "steps", "outcome"):
        assert np.array_equal(a[col], b[col]), col


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gesp_evo.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "mutate, needle",
    [
        (lambda d: d["learner"].update(sigmaa=1.0), "learner.sigmaa: unknown field"),
        (lambda d: d["task"].update(t_max="long"), "task.t_max"),
        (lambda d: d.update(stopper={"type": "gesp", "t_grace": 200}), "t_grace"),
        (lambda d: d.update(budget={"steps": -10}), "budget.steps"),
        (lambda d: d.update(stopper={"type": "gesp"}), "t_grace"),
        (lambda d: d["task"].update(env_id="NoSuchEnv-v9"), "task.env_id"),
    ],
)
def test_bad_config_is_one_line_exit_2_and_writes_nothing(tmp_path, mutate, needle):
    data = yaml.safe_load(PENDULUM.read_text())
    mutate(data)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    r = cli("run", str(bad), "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr
    if "env_id" not in needle:
        assert str(bad) in lines[0]
    assert not out.exists()


def test_missing_file_and_bad_override(tmp_path):
    r = cli("run", str(tmp_path / "nope.yaml"), cwd=tmp_path)
    assert r.returncode == 2 and "not found" in r.stderr and "nope.yaml" in r.stderr
    r = cli("run", str(PENDULUM), "--set", "budget", cwd=tmp_path)
    assert r.returncode == 2 and "key=value" in r.stderr
    assert not (tmp_path / "runs").exists()


def test_compare_and_report(tmp_path):
    suite = {
        "name": "tiny", "base": str(small(tmp_path)), "seeds": [0, 1],
        "axes": {"stopper": {"standard": {"stopper": {"type": "never"}},
                             "gesp": {"stopper": {"type": "gesp", "grace_fraction": 0.2}}}},
        "set": {"budget.steps": 3000},
    }
    sp = tmp_path / "suite.yaml"
    sp.write_text(yaml.safe_dump(suite))
    assert main(["compare", str(sp), "--out", str(tmp_path / "cmp"), "--quiet"]) == 0
    md = (tmp_path / "cmp" / "report" / "report.md").read_text()
    assert "| standard | 2 |" in md and "| gesp | 2 |" in md
    assert (tmp_path / "cmp" / "report" / "attainment.png").stat().st_size > 10_000
    # re-running skips finished cells and gives the same report
    assert main(["compare", str(sp), "--out", str(tmp_path / "cmp"), "--quiet"]) == 0
    assert (tmp_path / "cmp" / "report" / "report.md").read_text() == md


def test_stopper_sync_sets_when_the_reference_may_change(tmp_path):
    cfg_path = small(tmp_path)
    stops_in_first_generation = {}
    for sync in (None, 1):
        cfg, raw = load_experiment(cfg_path, {"stopper_sync": sync, "budget.steps": 8000,
                                              "learner.popsize": 30})
        run_experiment(cfg, raw, tmp_path / f"sync{sync}", progress=False)
        ev = table(tmp_path / f"sync{sync}" / "run.db")
        first = ev["generation"] == 0
        stops_in_first_generation[sync] = int((ev["outcome"][first] == "stopped").sum())
    # a whole generation shares one frozen stopper: no reference exists during generation 0
    assert stops_in_first_generation[None] == 0
    assert stops_in_first_generation[1] > 0


def test_ray_executor_matches_serial_or_says_how_to_install(tmp_path):
    import importlib.util

    from gesp_evo.errors import MissingExtraError

    cfg_path = small(tmp_path)
    over = {"executor.type": "ray", "executor.workers": 2, "budget.steps": 2000}
    cfg, raw = load_experiment(cfg_path, over)
    if importlib.util.find_spec("ray") is None:
        with pytest.raises(MissingExtraError, match=r"pip install 'gesp-evo\[ray\]'"):
            run_experiment(cfg, raw, tmp_path / "ray", progress=False)
        assert not (tmp_path / "ray").exists()  # failed before writing anything
        return
    run_experiment(cfg, raw, tmp_path / "ray", progress=False)
    serial, raw_s = load_experiment(cfg_path, {"budget.steps": 2000})
    run_experiment(serial, raw_s, tmp_path / "serial", progress=False)
    a, b = table(tmp_path / "ray" / "run.db"), table(tmp_path / "serial" / "run.db")
    assert np.array_equal(a["fitness"], b["fitness"])


def test_kept_curves_round_trip_through_the_store(tmp_path):
    cfg, raw = load_experiment(small(tmp_path), {"output.keep_curves": True,
                                                 "budget.steps": 1500})
    run_experiment(cfg, raw, tmp_path / "curves", progress=False)
    s = Store.open(tmp_path / "curves")
    ev, curves = s.evaluations(), s.curves()
    s.close()
    assert [len(c) for c in curves] == list(ev["steps"])
    assert all(np.float32(f) == c[-1] for f, c in zip(ev["fitness"], curves, strict=True))


MODULAR2D = ROOT / "configs" / "modular2d" / "lsystem_gesp.yaml"


@pytest.mark.parametrize(
    "write, needle",
    [
        (lambda p: p.write_bytes(b"\xff\xfe\x00name: x\n"), "not UTF-8 text"),
        (lambda p: p.mkdir(), "is a directory"),
        (lambda p: p.write_text("- 1\n- 2\n"), "must be a mapping"),
        (lambda p: p.write_text(""), "must be a mapping"),
        (lambda p: p.write_text("name: [unclosed\n"), "not valid YAML"),
        (lambda p: p.write_text(MODULAR2D.read_text().replace("rough_seed4", "nowhere")),
         "unknown terrain 'nowhere'"),
        (lambda p: (p.with_name("t.yaml").write_bytes(b"\xffkind: flat"),
                    p.write_text(MODULAR2D.read_text().replace("rough_seed4", "t.yaml"))),
         "not UTF-8 text"),
        (lambda p: (p.with_name("a.yaml").write_bytes(b"\xff\xfe"),
                    p.write_text(yaml.safe_dump({
                        "name": "a", "task": {"type": "arena", "arena": str(p.with_name("a.yaml"))},
                        "learner": {"type": "nipes"}, "stopper": {"type": "never"},
                        "budget": {"steps": 100}}))),
         "not UTF-8 text"),
    ],
    ids=["binary", "directory", "list", "empty", "yaml-syntax", "unknown-terrain",
         "binary-terrain", "binary-arena"],
)
def test_malformed_inputs_are_one_line_errors(tmp_path, capsys, write, needle):
    """Bad files anywhere in a config (the config, its terrain, its arena) end in one line
    naming the problem and exit status 2, never a traceback, and write no run."""
    bad = tmp_path / "exp.yaml"
    write(bad)
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gesp-evo: error: ") and needle in err[0], err
    assert not (out / "run.db").exists()


def test_relative_arena_and_terrain_files_are_found_beside_the_config(tmp_path, monkeypatch):
    (tmp_path / "mine.yaml").write_text((ROOT / "gesp_evo" / "data" / "arenas" / "pillars.yaml").read_text())
    (tmp_path / "ground.yaml").write_text((ROOT / "gesp_evo" / "data" / "terrains" / "flat.yaml").read_text())
    arena = tmp_path / "arena_exp.yaml"
    arena.write_text(yaml.safe_dump({
        "name": "a", "task": {"type": "arena", "arena": "mine.yaml"}, "learner": {"type": "nipes"},
        "stopper": {"type": "never"}, "budget": {"steps": 100}}))
    flat = tmp_path / "flat_exp.yaml"
    flat.write_text(MODULAR2D.read_text().replace("rough_seed4", "ground.yaml"))
    monkeypatch.chdir(ROOT)  # somewhere else
    cfg, _ = load_experiment(arena)
    assert cfg.task.arena == str((tmp_path / "mine.yaml").resolve())
    cfg, _ = load_experiment(flat)
    assert cfg.task.terrain == str((tmp_path / "ground.yaml").resolve())
    cfg, _ = load_experiment(ROOT / "configs" / "modular2d" / "lsystem_gesp.yaml")
    assert cfg.task.terrain == "rough_seed4"  # shipped names stay names
