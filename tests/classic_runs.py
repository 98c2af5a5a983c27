"""Small Pendulum runs of the experiment platform, shared by the test files of its modules
(platform end to end, config, store, executors): the shipped GESP config at a budget of seconds,
and a store's evaluations table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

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
