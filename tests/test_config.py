"""The experiment config (gesp_evo/experiment/config.py): what a bad config, file or override
tells the user (one line naming the field or file, exit 2, nothing written), and where relative
arena and terrain files are looked for."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from gesp_evo.cli import main
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.config.stoppers import GESPConfig, start_index
from gesp_evo.stopping.risk import LADDERS
from tests.classic_runs import PENDULUM, ROOT


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gesp_evo.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "mutate, needle",
    [
        (lambda d: d["learner"].update(sigmaa=1.0), "learner.sigmaa: unknown field"),
        (lambda d: d["task"].update(t_max="long"), "task.t_max"),
        (lambda d: d.update(stopper={"type": "gesp", "t_grace": 200, "rule": "paper"}), "t_grace"),
        (lambda d: d.update(budget={"steps": -10}), "budget.steps"),
        (lambda d: d.update(stopper={"type": "gesp", "t_grace": 5, "grace_fraction": 0.1}),
         "stopper: give at most one of t_grace and grace_fraction"),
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


def test_a_stopper_named_without_its_knob_gets_the_documented_default():
    from gesp_evo.analysis.shadow import build
    from gesp_evo.stopping.risk import BUDGET_START_GRACE, LADDERS

    gesp = build({"type": "gesp"}, 4800, "maximize")
    assert (gesp.rule, gesp.t_grace) == ("simple", 960)  # docs/stopping.md, Defaults
    assert build({"type": "gesp", "t_grace": 130, "rule": "paper"}, 4800, "maximize").rule == "paper"
    # a body stopper's risk budget starts where a config naming no knob stays; GESP's walk starts
    # at 0.5, not at its everyday 0.2 (docs/stopping.md, "Where to start")
    assert LADDERS["gesp"].setting(LADDERS["gesp"].start) == 0.5 == BUDGET_START_GRACE
    budget = GESPConfig(type="gesp", risk=0.05)
    assert LADDERS["gesp"].setting(start_index(budget)) == 0.5
    for name, knob, default in (("percentile", "q", 25.0), ("rungs", "eta", 3),
                                ("no_gain", "ratio", 0.5)):
        stopper = build({"type": name}, 40, "maximize")
        assert getattr(stopper, knob) == default == LADDERS[name].setting(LADDERS[name].start)


def test_missing_file_and_bad_override(tmp_path):
    r = cli("run", str(tmp_path / "nope.yaml"), cwd=tmp_path)
    assert r.returncode == 2 and "not found" in r.stderr and "nope.yaml" in r.stderr
    r = cli("run", str(PENDULUM), "--set", "budget", cwd=tmp_path)
    assert r.returncode == 2 and "key=value" in r.stderr
    assert not (tmp_path / "runs").exists()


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


def test_the_inherit_config_is_lsystem_gesp_with_inheritance() -> None:
    """configs/nested/lsystem_gesp_inherit.yaml differs from lsystem_gesp.yaml in its name and
    ``nested.init`` only, as the grid at scale's best+inherit differs from its gesp_simple (the
    grid's population, inner budget and run budget are smaller than these configs')."""
    plain = yaml.safe_load((ROOT / "configs" / "nested" / "lsystem_gesp.yaml").read_text())
    inherit = yaml.safe_load((ROOT / "configs" / "nested" / "lsystem_gesp_inherit.yaml").read_text())
    assert inherit["nested"].pop("init") == "inherit"
    assert {**inherit, "name": plain["name"]} == plain
    cfg, _ = load_experiment(ROOT / "configs" / "nested" / "lsystem_gesp_inherit.yaml")
    assert cfg.nested is not None and cfg.nested.init == "inherit"


def test_the_inherit_risk_config_is_the_inherit_config_under_a_budget_from_grace_half() -> None:
    """configs/nested/lsystem_gesp_inherit_risk.yaml is lsystem_gesp_inherit.yaml with its inner
    GESP under ``risk: 0.05`` from grace 0.5 t_max, auditing every 5th inner stop, as the grid at
    scale's gesp_paper+risk+inherit+from0.5 (the paper's rule, a budget's default there)."""
    nested = ROOT / "configs" / "nested"
    inherit = yaml.safe_load((nested / "lsystem_gesp_inherit.yaml").read_text())
    risk = yaml.safe_load((nested / "lsystem_gesp_inherit_risk.yaml").read_text())
    assert risk.pop("stopper") == {"type": "gesp", "risk": 0.05, "grace_fraction": 0.5}
    assert risk["nested"].pop("inner_audit") == {"every": 5}
    assert {**risk, "name": inherit["name"], "stopper": inherit["stopper"]} == inherit
    cfg, _ = load_experiment(nested / "lsystem_gesp_inherit_risk.yaml")
    assert LADDERS["gesp"].setting(start_index(cfg.stopper)) == 0.5
    assert cfg.stopper.rule is None and LADDERS["gesp"].under_budget == {"rule": "paper"}


def test_the_arena_inherit_risk_config_is_the_arena_gesp_config_inherited_under_a_budget() -> None:
    """configs/nested/arena_obstacles_gesp_inherit_risk.yaml is arena_obstacles_gesp.yaml with
    ``nested.init: inherit`` and its inner GESP under ``risk: 0.05`` from grace 0.5 t_max on the
    budget's default rule, auditing every 20th inner stop (the grid's arena arm)."""
    nested = ROOT / "configs" / "nested"
    plain = yaml.safe_load((nested / "arena_obstacles_gesp.yaml").read_text())
    risk = yaml.safe_load((nested / "arena_obstacles_gesp_inherit_risk.yaml").read_text())
    assert risk.pop("stopper") == {"type": "gesp", "risk": 0.05, "grace_fraction": 0.5}
    assert risk["nested"].pop("inner_audit") == {"every": 20}
    assert risk["nested"].pop("init") == "inherit"
    assert {**risk, "name": plain["name"], "stopper": plain["stopper"]} == plain
    cfg, _ = load_experiment(nested / "arena_obstacles_gesp_inherit_risk.yaml")
    assert LADDERS["gesp"].setting(start_index(cfg.stopper)) == 0.5
