"""The project's NEAT: genomes and their networks, variation, speciation, the learner's ranking
and checkpoints, and NEAT as an ordinary gym-task learner on the platform (no extra needed)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from gesp_evo.encodings import EncodingError, genome_from_dict
from gesp_evo.encodings.neat import (
    ConnectionGene,
    MutationSettings,
    NEATGenome,
    NodeGene,
    NodeIds,
    crossover,
    distance,
    mutate_genome,
)
from gesp_evo.errors import ConfigError
from gesp_evo.evolvers.neat import NEAT
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store


def ev(f: float, outcome: str = "completed", eligible: bool = True) -> SimpleNamespace:
    return SimpleNamespace(fitness=f, outcome=outcome, eligible=eligible, steps=1)


def evolved(seed: int, n: int = 40) -> list[NEATGenome]:
    """Genomes after ``n`` rounds of structural and weight mutation (shared node ids)."""
    rng = np.random.default_rng(seed)
    g = NEATGenome.initial(4, 2, rng, connection="full")
    ids = NodeIds(g.first_hidden)
    settings = MutationSettings(activation_options=("sigmoid", "tanh", "relu"),
                                activation_mutate_rate=0.3, node_add_prob=0.5)
    out = []
    for _ in range(n):
        g = mutate_genome(g, rng, settings, ids)
        out.append(g)
    return out


def test_network_computes_the_weighted_sum_through_a_hidden_node():
    g = NEATGenome(2, 1, (NodeGene(2, 0.5, "identity"), NodeGene(3, -1.0, "relu")),
                   (ConnectionGene(0, 3, 2.0), ConnectionGene(3, 2, 3.0),
                    ConnectionGene(1, 2, -1.0), ConnectionGene(1, 3, 9.0, enabled=False)))
    # hidden = relu(-1 + 2 x0); out = 0.5 + 3 hidden - x1 (the disabled edge is ignored)
    assert g.activate([2.0, 1.0]) == [0.5 + 3 * 3.0 - 1.0]
    assert g.activate([0.0, 1.0]) == [-0.5]


def test_invalid_genomes_are_rejected():
    out = (NodeGene(2, 0.0, "identity"),)
    with pytest.raises(EncodingError, match="cycle"):
        NEATGenome(2, 1, out + (NodeGene(3), NodeGene(4)),
                   (ConnectionGene(3, 4, 1.0), ConnectionGene(4, 3, 1.0)))
    with pytest.raises(EncodingError, match="names no node"):
        NEATGenome(2, 1, out, (ConnectionGene(7, 2, 1.0),))
    with pytest.raises(EncodingError, match="activation"):
        NEATGenome(2, 1, (NodeGene(2, 0.0, "cube"),), ())


def test_mutation_keeps_genomes_valid_acyclic_and_round_trips_through_json():
    for g in evolved(0) + evolved(1):
        again = genome_from_dict(json.loads(json.dumps(g.to_dict())))
        assert again == g
        assert len({c.key for c in g.connections}) == len(g.connections)
        x = [0.3, -1.0, 2.0, 0.5]
        assert again.activate(x) == g.activate(x)
    last = evolved(0)[-1]
    assert len(last.nodes) > 2 and len(last.connections) > 0  # it did grow


def test_same_split_in_one_generation_gets_the_same_node_id():
    rng = np.random.default_rng(0)
    g = NEATGenome.initial(1, 1, rng, connection="full")  # one connection: 0 -> 1
    ids = NodeIds(g.first_hidden)
    split = MutationSettings(node_add_prob=1.0, node_delete_prob=0.0, conn_add_prob=0.0,
                             conn_delete_prob=0.0)
    a = mutate_genome(g, rng, split, ids)
    b = mutate_genome(g, rng, split, ids)
    assert [n.id for n in a.nodes] == [n.id for n in b.nodes] == [1, 2]
    assert ids.next_id == 3


def test_crossover_keeps_the_fitter_parents_structure_and_distance_is_a_metric_of_sorts():
    a, b = evolved(2)[-1], evolved(3)[-1]
    child = crossover(a, b, np.random.default_rng(0))
    assert {c.key for c in child.connections} == {c.key for c in a.connections}
    assert [n.id for n in child.nodes] == [n.id for n in a.nodes]
    assert distance(a, a, 2.0, 0.5) == 0.0
    assert distance(a, b, 2.0, 0.5) == pytest.approx(distance(b, a, 2.0, 0.5))
    assert distance(a, b, 2.0, 0.5) > 0.0


def synthetic_run(seed: int, gens: int, learner: NEAT | None = None) -> tuple[NEAT, list]:
    """NEAT told a fixed function of each network's output; returns the learner and the
    populations asked."""
    learner = learner or NEAT(3, 2, np.random.default_rng(seed), population=20)
    asked = []
    for _ in range(gens):
        pop = learner.ask()
        asked.append([g.to_dict() for g in pop])
        learner.tell(pop, [ev(-abs(g.activate([1.0, 0.5, -0.5])[0] - 0.7)) for g in pop])
    return learner, asked


def test_learner_is_deterministic_per_seed_and_never_touches_global_random_state():
    import random

    before_np = np.random.get_state()[1].copy()  # noqa: NPY002 (checking it is untouched)
    before_py = random.getstate()
    _, a = synthetic_run(5, 6)
    _, b = synthetic_run(5, 6)
    _, c = synthetic_run(6, 6)
    assert a == b and a != c
    assert np.array_equal(np.random.get_state()[1], before_np)  # noqa: NPY002
    assert random.getstate() == before_py


def test_learner_state_round_trips_through_json_and_continues_identically():
    learner, _ = synthetic_run(7, 4)
    state = json.loads(json.dumps(learner.state_dict()))
    other = NEAT(3, 2, np.random.default_rng(999), population=20)
    other.load_state_dict(state)
    _, cont_a = synthetic_run(0, 3, learner)
    _, cont_b = synthetic_run(0, 3, other)
    assert cont_a == cont_b


@pytest.mark.parametrize("censoring, elite", [("value_at_stop", 0), ("rank_below_completed", 1)])
def test_censoring_decides_which_genome_survives_as_elite(censoring, elite):
    learner = NEAT(2, 1, np.random.default_rng(0), population=4, elitism=1, species_elitism=1,
                   compatibility_threshold=100.0, censoring=censoring)
    pop = learner.ask()
    assert len(learner.species) == 1
    # genome 0 was cut short by GESP at a partial value above every completed one
    learner.tell(pop, [ev(10.0, "stopped", False), ev(5.0), ev(1.0), ev(0.0)])
    nxt = learner.ask()
    assert nxt[0] is pop[elite]
    assert all(g is not pop[i] for g in nxt[1:] for i in range(4) if i != elite)


def test_learner_rejects_a_foreign_batch():
    learner = NEAT(2, 1, np.random.default_rng(0), population=4)
    pop = learner.ask()
    with pytest.raises(ValueError, match=r"the batch that ask\(\) returned, in order"):
        learner.tell(list(reversed(pop)), [ev(0.0)] * 4)


def neat_cartpole(tmp_path, **extra) -> tuple[object, dict]:
    data = {
        "name": "neat_cartpole", "seed": 0,
        "task": {"type": "gym", "env_id": "CartPole-v1", "t_max": 500, "policy": {"type": "neat"}},
        "learner": {"type": "neat", "population": 30, "initial_connection": "full",
                    "mutation": {"activation_default": "tanh", "activation_options": ["tanh"]}},
        "budget": {"generations": 10}, "reevaluate": {"final_episodes": 2}, **extra,
    }
    p = tmp_path / "neat.yaml"
    p.write_text(yaml.safe_dump(data))
    return load_experiment(p)


def test_neat_learns_cartpole_through_the_platform(tmp_path):
    cfg, raw = neat_cartpole(tmp_path)
    summary = run_experiment(cfg, raw, tmp_path / "run", progress=False)
    assert summary.generations == 10 and summary.best_fitness == 500.0
    store = Store.open(tmp_path / "run")
    try:
        finals = store.reevaluations("final")
        assert [r["fitness"] for r in finals] == [500.0, 500.0]  # the stored genome, rebuilt
        assert store.evaluations()["fitness"][:30].max() < 500.0  # it was learned, not given
    finally:
        store.close()


def test_neat_needs_a_neat_policy(tmp_path):
    cfg, raw = neat_cartpole(tmp_path)
    raw["task"]["policy"] = {"type": "linear"}
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(raw))
    cfg, raw = load_experiment(p)
    with pytest.raises(ConfigError, match="policy.type=neat"):
        run_experiment(cfg, raw, tmp_path / "bad", progress=False)


def test_a_resumed_neat_run_under_gesp_matches_the_uninterrupted_one(tmp_path):
    stopper = {"stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"}}
    cfg, raw = neat_cartpole(tmp_path, **stopper)
    raw["task"] = {"type": "gym", "env_id": "Pendulum-v1", "t_max": 200, "policy": {"type": "neat"}}
    raw["budget"] = {"generations": 4}
    raw["learner"]["population"] = 12
    full = tmp_path / "full.yaml"
    full.write_text(yaml.safe_dump(raw))
    cfg, raw = load_experiment(full)
    run_experiment(cfg, raw, tmp_path / "full", progress=False)
    short, raw_s = load_experiment(full, {"budget": {"generations": 2}})
    run_experiment(short, raw_s, tmp_path / "cut", progress=False)
    run_experiment(cfg, raw, tmp_path / "cut", progress=False, resume=True)
    tables = []
    for d in ("full", "cut"):
        store = Store.open(tmp_path / d)
        try:
            tables.append(store.evaluations())
        finally:
            store.close()
    a, b = tables
    assert len(a["fitness"]) == 4 * 12 and (a["outcome"] == "stopped").any()
    for col in ("fitness", "steps", "outcome"):
        assert np.array_equal(a[col], b[col]), col
