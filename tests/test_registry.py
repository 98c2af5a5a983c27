"""The registry (gesp_evo/experiment/registry.py), which builds stoppers, learners and genomes
from their configs: every learner meets the ask/tell protocol, a stopper inside any_of keeps the
direction, and a genome class registered at run time is usable from a config."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]


def test_every_learner_meets_the_ask_tell_protocol_and_ask_is_idempotent():
    from gesp_evo.encodings.vector import VectorGenome
    from gesp_evo.experiment import config as C
    from gesp_evo.experiment.config.registered import TABLES
    from gesp_evo.experiment.loop import AskTellLearner
    from gesp_evo.experiment.registry import build_learner

    for name, entry in TABLES["learner"].items():
        model = entry.model
        cfg = model.model_validate({"type": name})
        rng = np.random.default_rng(0)
        if model.__name__ == "NEATConfig":  # NEAT grows networks: sized by inputs and outputs
            learner = cfg.build(3, 1, rng, "maximize")
        else:
            learner = build_learner(cfg, 6, rng, "maximize",
                                    lambda r: VectorGenome.random(r, size=6))
        assert isinstance(learner, AskTellLearner), model
        a, b = learner.ask(), learner.ask()
        assert len(a) == len(b) and all(np.array_equal(np.asarray(getattr(x, "values", x)),
                                                       np.asarray(getattr(y, "values", y)))
                                        for x, y in zip(a, b, strict=True)), model
    assert TABLES["learner"]["mu_lambda"].model is C.MuLambdaConfig


def test_a_genome_class_registered_in_a_test_is_usable_from_a_config(tmp_path, monkeypatch):
    from gesp_evo.encodings import GENOMES, DirectGenome

    class TinyDirect(DirectGenome):
        kind = "tiny_direct"

    monkeypatch.setitem(GENOMES, "tiny_direct", TinyDirect)
    cfg, raw = load_experiment(ROOT / "configs" / "modular2d" / "direct_gesp.yaml",
                               {"task.genome.type": "tiny_direct", "budget.steps": 3000,
                                "learner.population": 4, "reevaluate.each_generation": False})
    summary = run_experiment(cfg, raw, tmp_path / "r", progress=False)
    assert summary.evaluations >= 4


def test_no_movement_inside_any_of_keeps_the_direction():
    from pydantic import TypeAdapter

    from gesp_evo.experiment import config as C
    from gesp_evo.experiment.registry import build_stopper

    cfg = TypeAdapter(C.StopperConfig).validate_python(
        {"type": "any_of", "stoppers": [{"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
                                        {"type": "no_movement"}]})
    s = build_stopper(cfg, 100, "minimize")
    assert s.direction == "minimize"
    assert [c.direction for c in s.stoppers] == ["minimize", "minimize"]
