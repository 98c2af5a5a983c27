"""Small Pendulum runs of the experiment platform, shared by the test files of its modules
(platform end to end, config, store, executors): the shipped GESP config at a budget of seconds,
a store's evaluations table, and the Pendulum run the resilience and executor tests kill and
compare (``GYM``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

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


GYM: dict[str, Any] = {
    "name": "kill_gym", "seed": 3,
    "task": {"type": "gym", "env_id": "Pendulum-v1", "t_max": 100, "policy": {"type": "linear"}},
    "learner": {"type": "cmaes", "sigma0": 1.0, "popsize": 6},
    "stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
    "budget": {"generations": 8},
    "reevaluate": {"each_generation": True, "final_episodes": 2},
    "output": {"checkpoint_every": 2},
}
