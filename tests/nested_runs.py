"""A tiny nested run of the 2D world (two-level GESP), shared by the nested and store tests."""

from __future__ import annotations

from pathlib import Path

from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]
TWO_LEVEL = ROOT / "configs" / "nested" / "lsystem_gesp_two_level.yaml"


#: a tiny nested run: 2 outer generations of 4 bodies, 6 inner evaluations each
TINY = {
    "learner.mu": 2, "learner.lambda": 4, "nested.learner.popsize": 3,
    "nested.budget.evaluations": 6, "nested.body_stopper.grace_fraction": 0.34,
    "task.t_max": 600, "stopper.t_grace": 60, "budget.generations": 2,
    "budget.steps": 10_000_000, "reevaluate.final_episodes": 0,
}


def tiny(**extra: object) -> dict[str, object]:
    return {**TINY, **extra}


def run(tmp_path: Path, name: str, **over: object) -> Path:
    cfg, raw = load_experiment(TWO_LEVEL, tiny(**over))
    run_experiment(cfg, raw, tmp_path / name, progress=False)
    return tmp_path / name / "run.db"
