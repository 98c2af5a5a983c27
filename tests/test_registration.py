"""Registration from outside the package (gesp_evo.experiment.config.register) and plugins found
three ways (gesp_evo.experiment.config.plugins).

A stopper or learner registered with its class alone gets a config model derived from its
constructor (types, defaults, bounds, docstring descriptions); a config names it by its ``type``,
a wrong value is a one-line error, ``gesp-evo schema`` shows its fields, and a run builds it
with ``direction`` / ``t_max`` filled by the platform. A plugin module is imported from a
config's ``plugins:``, from ``--plugin`` and from an installed package's entry point; a missing
one, or one that raises, is one line and exit 2.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
import yaml

from gesp_evo.cli import main
from gesp_evo.errors import ConfigError
from gesp_evo.experiment.config import registered

PLUGIN = textwrap.dedent('''
    """A test plugin: a stopper and a learner registered with their classes alone."""
    from typing import Annotated

    import numpy as np
    from pydantic import Field

    from gesp_evo.experiment import register_learner, register_stopper
    from gesp_evo.stopping import Stopper


    class Patience(Stopper):
        """Stop after ``patience`` steps without a new best.

        Args:
            patience: steps without improvement that end the evaluation.
            margin: an improvement must exceed this.
        """

        name = "patience"

        def __init__(self, patience: Annotated[int, Field(gt=0)], margin: float = 0.0,
                     t_max: int = 0, direction: str = "maximize") -> None:
            super().__init__(direction)
            self.patience, self.margin, self.t_max = patience, margin, t_max
            self._best, self._since = -np.inf, 0

        def begin(self) -> None:
            self._best, self._since = -np.inf, 0

        def report(self, t, f, info=None):
            if self._s * f > self._best + self.margin:
                self._best, self._since = self._s * f, 0
                return False
            self._since += 1
            return self._since >= self.patience


    class RandomSearch:
        """Sample ``popsize`` vectors from N(0, sigma) each generation; keep the best."""

        def __init__(self, n_params: int, rng: np.random.Generator, *,
                     popsize: Annotated[int, Field(gt=1)] = 6, sigma: float = 1.0,
                     direction: str = "maximize") -> None:
            self.n, self.rng, self.popsize, self.sigma = n_params, rng, popsize, sigma
            self.sign = 1.0 if direction == "maximize" else -1.0
            self._pending = None
            self._best = None

        @property
        def done(self):
            return False

        @property
        def best(self):
            return self._best

        def ask(self):
            if self._pending is None:
                self._pending = [self.sigma * self.rng.standard_normal(self.n)
                                 for _ in range(self.popsize)]
            return self._pending

        def tell(self, candidates, evaluations):
            for x, ev in zip(candidates, evaluations):
                if ev.eligible and (self._best is None
                                    or self.sign * ev.fitness > self.sign * self._best[1]):
                    self._best = (x, float(ev.fitness))
            self._pending = None

        def state_dict(self):
            return {"rng": self.rng.bit_generator.state, "best": None if self._best is None
                    else [list(map(float, self._best[0])), self._best[1]]}

        def load_state_dict(self, state):
            self.rng.bit_generator.state = state["rng"]
            self._best = None if state["best"] is None else (np.asarray(state["best"][0]),
                                                             state["best"][1])


    register_stopper("patience", Patience)
    register_learner("random_search", RandomSearch)
''')

CONFIG = {
    "name": "plugged", "seed": 1,
    "task": {"type": "gym", "env_id": "Pendulum-v1", "t_max": 50},
    "learner": {"type": "random_search", "popsize": 4},
    "stopper": {"type": "patience", "patience": 5},
    "budget": {"generations": 2},
}


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """A directory on sys.path holding the plugin module ``gx_plugin``; the registry's tables
    are restored after the test."""
    saved = {kind: dict(table) for kind, table in registered.TABLES.items()}
    (tmp_path / "gx_plugin.py").write_text(PLUGIN)
    (tmp_path / "gx_raises.py").write_text("raise RuntimeError('no licence for the simulator')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)  # a run without --out writes to ./runs
    yield tmp_path
    import sys

    for name in ("gx_plugin", "gx_raises"):
        sys.modules.pop(name, None)
    for kind, table in saved.items():
        registered.TABLES[kind].clear()
        registered.TABLES[kind].update(table)
    registered._rebuild()


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_derived_model_has_the_constructors_fields_bounds_and_descriptions(plugin_dir):
    import gx_plugin  # noqa: F401  (registers)

    model = registered.TABLES["stopper"]["patience"].model
    fields = model.model_fields
    assert sorted(fields) == ["margin", "patience", "type"]  # direction, t_max: the platform's
    assert fields["patience"].is_required()
    assert fields["patience"].description == "steps without improvement that end the evaluation."
    assert fields["margin"].default == 0.0
    assert fields["type"].description == "Stop after ``patience`` steps without a new best."
    with pytest.raises(ConfigError, match="already registered"):
        from gesp_evo.experiment import register_stopper
        from gesp_evo.stopping import NeverStop

        register_stopper("patience", NeverStop)


def test_a_config_names_registered_kinds_and_a_run_builds_them(plugin_dir, tmp_path, capsys):
    cfg_path = _write(tmp_path / "exp.yaml", {**CONFIG, "plugins": ["gx_plugin"]})
    out = tmp_path / "run"
    assert main(["run", str(cfg_path), "--out", str(out), "--quiet"]) == 0
    from gesp_evo.experiment import Store

    with Store.open(out) as store:
        ev = store.evaluations()
        meta = store.meta()
    assert len(ev["idx"]) == 8
    assert set(ev["stopped_by"]) <= {"patience", None} and "patience" in set(ev["stopped_by"])
    assert meta["stopper_label"] == "patience"
    # the platform filled t_max and direction
    from gesp_evo.experiment.config import validate_experiment
    from gesp_evo.experiment.registry import build_stopper

    cfg = validate_experiment({**CONFIG, "direction": "minimize"}, "x")
    s = build_stopper(cfg.stopper, 50, cfg.direction)
    assert (s.patience, s.t_max, s.direction) == (5, 50, "minimize")
    # a derived model's config pickles (a process executor sends it to its workers)
    import pickle

    assert pickle.loads(pickle.dumps(cfg.stopper)) == cfg.stopper
    assert pickle.loads(pickle.dumps(cfg.learner)) == cfg.learner


def test_a_wrong_field_of_a_registered_stopper_is_one_line(plugin_dir, tmp_path, capsys):
    bad = {**CONFIG, "plugins": ["gx_plugin"], "stopper": {"type": "patience", "patience": "x"}}
    assert main(["run", str(_write(tmp_path / "bad.yaml", bad)), "--quiet"]) == 2
    assert capsys.readouterr().err == (
        f"gesp-evo: error: {tmp_path / 'bad.yaml'}: stopper.patience: Input should be a valid "
        "integer, unable to parse string as an integer\n")
    zero = {**bad, "stopper": {"type": "patience", "patience": 0}}
    assert main(["run", str(_write(tmp_path / "zero.yaml", zero)), "--quiet"]) == 2
    assert capsys.readouterr().err.endswith("stopper.patience: Input should be greater than 0\n")
    assert not (tmp_path / "runs").exists()


def test_a_run_given_plugin_flag_records_it_and_resume_imports_it(plugin_dir, tmp_path):
    import sqlite3
    import sys

    out = tmp_path / "run"
    cfg_path = _write(tmp_path / "exp.yaml", CONFIG)
    assert main(["run", str(cfg_path), "--out", str(out), "--quiet", "--plugin", "gx_plugin"]) == 0
    conn = sqlite3.connect(out / "run.db")
    raw = json.loads(conn.execute("SELECT value FROM meta WHERE key = 'raw_config'").fetchone()[0])
    with conn:
        conn.execute("UPDATE meta SET value = ? WHERE key = 'status'", (json.dumps("running"),))
    conn.close()
    assert raw["plugins"] == ["gx_plugin"]
    sys.modules.pop("gx_plugin")  # a fresh process: nothing registered but the store's plugins
    for kind, name in (("stopper", "patience"), ("learner", "random_search")):
        registered.TABLES[kind].pop(name)
    registered._rebuild()
    assert main(["resume", str(out), "--quiet"]) == 0
    assert "patience" in registered.TABLES["stopper"]


def test_schema_shows_a_plugins_fields(plugin_dir, capsys):
    assert main(["schema", "--plugin", "gx_plugin"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["$defs"]["PatienceConfig"]["properties"]["patience"] == {
        "description": "steps without improvement that end the evaluation.",
        "exclusiveMinimum": 0, "title": "Patience", "type": "integer"}
    assert "RandomSearchConfig" in schema["$defs"]


def test_an_entry_point_plugin_is_loaded(plugin_dir, tmp_path, capsys):
    dist = plugin_dir / "gx_plugin_pkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: gx-plugin-pkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[gesp_evo.plugins]\ngx = gx_plugin\n")
    cfg_path = _write(tmp_path / "exp.yaml", CONFIG)  # no plugins: list, no --plugin
    assert main(["run", str(cfg_path), "--out", str(tmp_path / "run"), "--quiet"]) == 0


@pytest.mark.parametrize("how", ["config", "flag"])
def test_an_unknown_or_raising_plugin_is_one_line_and_exit_2(how, plugin_dir, tmp_path, capsys):
    for module, says in (("gx_nowhere", "no module named 'gx_nowhere'"),
                         ("gx_raises", "gx_raises raised on import: RuntimeError: no licence "
                                       "for the simulator")):
        data = {**CONFIG, "learner": {"type": "cmaes"}, "stopper": {"type": "never"}}
        if how == "config":
            data["plugins"] = [module]
            args = ["run", str(_write(tmp_path / "exp.yaml", data)), "--quiet"]
            where = f"{tmp_path / 'exp.yaml'}: plugins"
        else:
            args = ["run", str(_write(tmp_path / "exp.yaml", data)), "--quiet", "--plugin", module]
            where = "--plugin"
        assert main(args) == 2
        assert capsys.readouterr().err == f"gesp-evo: error: {where}: {says}\n"
    assert not (tmp_path / "runs").exists()


def test_an_entry_point_that_raises_is_one_line_and_said_again(plugin_dir, capsys):
    dist = plugin_dir / "gx_broken-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: gx-broken\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[gesp_evo.plugins]\nbroken = gx_raises\n")
    for _ in range(2):
        assert main(["schema"]) == 2
        assert capsys.readouterr().err == (
            "gesp-evo: error: entry point 'broken' (gesp_evo.plugins: gx_raises) raised on "
            "import: RuntimeError: no licence for the simulator\n")
