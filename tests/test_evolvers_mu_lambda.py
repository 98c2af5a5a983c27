"""The (mu + lambda) ES: elitism, tie handling, censoring in the survivor pool, checkpoints."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gesp_evo.encodings import DirectGenome
from gesp_evo.evaluation import Evaluation
from gesp_evo.evolvers.mu_lambda import MuPlusLambda
from tests.learners_kit import Toy, ev, tell_all


def test_keeps_the_best_when_offspring_are_worse():
    learner = MuPlusLambda(Toy, np.random.default_rng(0), mu=3, lambda_=6)
    first = tell_all(learner, lambda g: ev(g.value))
    champion = max(first, key=lambda g: g.value)
    seen = [g.value for g in first]
    for _ in range(4):
        offspring = tell_all(learner, lambda g: ev(g.value))
        assert len(offspring) == 6
        seen += [g.value for g in offspring]
        # Survivors are the best mu of everything evaluated so far, the champion first.
        assert [g.value for g in learner.parents] == sorted(seen, reverse=True)[:3]
        assert learner.parents[0] is champion


def test_better_offspring_replace_parents_and_ties_keep_parents():
    learner = MuPlusLambda(lambda rng: Toy(0.0, step=+1.0), np.random.default_rng(0),
                           mu=2, lambda_=4)
    tell_all(learner, lambda g: ev(g.value))
    tell_all(learner, lambda g: ev(g.value))
    assert [g.value for g in learner.parents] == [1.0, 1.0]
    # Neutral offspring (same fitness) do not displace the parents.
    parents = list(learner.parents)
    batch = learner.ask()
    learner.tell(batch, [ev(1.0) for _ in batch])
    assert all(a is b for a, b in zip(learner.parents, parents, strict=True))


@pytest.mark.parametrize("policy", ["value_at_stop", "rank_below_completed"])
def test_censoring_decides_survival(policy):
    start = [Toy(0.0), Toy(1.0), Toy(2.0)]
    learner = MuPlusLambda(Toy, np.random.default_rng(0), mu=2, lambda_=1, censoring=policy,
                           initial_population=start[:2])
    batch = learner.ask()
    learner.tell(batch, [ev(10.0, "stopped", eligible=False), ev(1.0)])
    child = learner.ask()
    learner.tell(child, [Evaluation(fitness=float("nan"), steps=3, outcome="failed",
                                    eligible=False)])
    survivors = [g.value for g in learner.parents]
    assert survivors == ([0.0, 1.0] if policy == "value_at_stop" else [1.0, 0.0])
    assert learner.best[1] == 1.0  # the stopped 10.0 is not eligible


def test_state_dict_round_trip_and_determinism():
    def make(seed: int) -> MuPlusLambda:
        return MuPlusLambda(DirectGenome, np.random.default_rng(np.random.SeedSequence(seed)),
                            mu=4, lambda_=8)

    def fitness(g: DirectGenome) -> Evaluation:
        body = g.decode()
        return ev(len(body.nodes) + sum(n.module.angle for n in body.nodes))

    def run(learner: MuPlusLambda, n: int) -> list[str]:
        out = []
        for _ in range(n):
            batch = tell_all(learner, fitness)
            out.append(json.dumps([g.to_dict() for g in batch]))
        return out

    a = make(1)
    assert run(a, 2) == run(make(1), 2)
    b = make(2)
    b.load_state_dict(json.loads(json.dumps(a.state_dict(), allow_nan=False)))
    assert run(a, 3) == run(b, 3)
    assert [g.to_dict() for g in a.parents] == [g.to_dict() for g in b.parents]
