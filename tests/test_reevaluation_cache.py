"""Each generation's best is re-evaluated once per distinct genome: a repeat reuses the result
(a re-evaluation is a pure function of genome and seed), and the stored rows do not change."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from gesp_evo.experiment import runner
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.problems_modular2d import Modular2DProblem
from gesp_evo.experiment.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "modular2d" / "lsystem_standard.yaml"
# an elitist (mu + lambda) keeps its best across generations, so generation bests repeat
SMALL = {"learner": {"type": "mu_lambda", "mu": 2, "lambda": 2}, "budget": {"steps": 6000},
         "reevaluate": {"each_generation": True, "final_episodes": 1}}


def _run(tmp_path: Path, monkeypatch, name: str) -> tuple[list[str], list[tuple]]:
    calls: list[str] = []
    original = Modular2DProblem.reevaluate

    def counted(self, candidate, seed):
        calls.append(json.dumps(self.to_json(candidate), sort_keys=True))
        return original(self, candidate, seed)

    monkeypatch.setattr(Modular2DProblem, "reevaluate", counted)
    cfg, raw = load_experiment(CONFIG, overrides={"task.t_max": 150, "task.reeval_t_max": 200,
                                                  **SMALL})
    out = tmp_path / name
    run_experiment(cfg, raw, out, progress=False)
    conn = sqlite3.connect(out / "run.db")
    rows = conn.execute("SELECT r.generation, r.kind, r.episode, r.fitness, r.steps, r.outcome,"
                        " g.data FROM reevaluations r JOIN genomes g ON g.id = r.genome_id"
                        " ORDER BY r.rowid").fetchall()
    conn.close()
    return calls, rows


def test_a_repeated_generation_best_is_simulated_once(tmp_path: Path, monkeypatch) -> None:
    calls, rows = _run(tmp_path, monkeypatch, "a")
    genomes = [json.dumps(json.loads(r[6]), sort_keys=True) for r in rows]
    assert len(set(genomes)) < len(genomes), "the case must repeat a generation best"
    assert sorted(calls) == sorted(set(genomes))  # each distinct genome simulated exactly once
    by_genome: dict[str, tuple] = {}
    for g, r in zip(genomes, rows, strict=True):
        assert by_genome.setdefault(g, r[3:6]) == r[3:6]  # a repeat stores the same result


def test_the_cache_leaves_the_store_as_simulating_every_time(tmp_path: Path,
                                                             monkeypatch) -> None:
    _, cached = _run(tmp_path, monkeypatch, "a")

    def uncached(self, genome, seed):  # the re-evaluation as it was before the cache
        return runner._reevaluate(self.level.problem, self.level.problem.from_json(genome),
                                  seed, self.cfg.direction)

    monkeypatch.setattr(runner._Run, "reevaluated", uncached)
    calls, every_time = _run(tmp_path, monkeypatch, "b")
    assert len(calls) == len(every_time)
    assert cached == every_time
