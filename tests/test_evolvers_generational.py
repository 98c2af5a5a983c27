"""The paper's generational EA and the shared learner machinery: tournament semantics, no
elitism, censoring policies, the eligible best, checkpoints and determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gesp_evo.encodings import GENOMES, LSystemGenome
from gesp_evo.errors import LearnerError
from gesp_evo.evaluation import Evaluation
from gesp_evo.evolvers.base import rank_key, tournament
from gesp_evo.evolvers.generational import GenerationalEA
from tests.learners_kit import Toy, ev, tell_all


class FixedAspirants:
    """Stands in for a Generator: ``integers`` returns the given aspirant lists in turn."""

    def __init__(self, draws: list[list[int]]) -> None:
        self.draws = list(draws)

    def integers(self, low: int, high: int, size: int) -> np.ndarray:
        d = self.draws.pop(0)
        assert len(d) == size and all(low <= x < high for x in d)
        return np.array(d)


def keys(fs: list[float]) -> list[tuple[int, float]]:
    return [rank_key({"fitness": f, "outcome": "completed"}, "value_at_stop", 1.0) for f in fs]


# -- tournament -------------------------------------------------------------------------------
def test_tournament_best_wins_ties_go_to_the_first_drawn_and_draws_repeat():
    k = keys([1.0, 3.0, 3.0, 0.0, 2.0])
    rng = FixedAspirants([[2, 1, 1, 3], [1, 2, 0, 0], [3, 3, 3, 3], [0, 4, 3, 0]])
    assert tournament(k, rng, 4, 4) == [2, 1, 3, 4]


def test_tournament_uses_replacement_and_the_rng_as_documented():
    fs = [5.0, 1.0, 4.0, 2.0, 3.0, 0.0]
    rng = np.random.default_rng(42)
    got = tournament(keys(fs), rng, 200, 4)
    replica = np.random.default_rng(42)
    expected = []
    repeated = False
    for _ in range(200):
        a = [int(x) for x in replica.integers(0, 6, size=4)]
        repeated |= len(set(a)) < 4
        expected.append(max(a, key=lambda i: fs[i]))  # max keeps the first maximal element
    assert got == expected and repeated


# -- the generational EA ------------------------------------------------------------------------
def test_offspring_replace_the_population_without_elitism():
    learner = GenerationalEA(Toy, np.random.default_rng(0), population=10, tournament=4)
    first = tell_all(learner, lambda g: ev(g.value))
    best_before = max(g.value for g in first)
    second = learner.ask()
    assert len(second) == 10
    assert all(all(c is not p for p in first) for c in second)
    learner.tell(second, [ev(g.value) for g in second])
    # Every offspring is mutated (worse by 1): the best individual is lost, but ``best`` keeps it.
    assert max(g.value for g in learner.population) == best_before - 1
    assert learner.best[1] == best_before
    assert learner.generation == 2 and learner.evaluations == 20


def test_every_winner_is_mutated_from_the_tournament_winner():
    learner = GenerationalEA(Toy, np.random.default_rng(3), population=8, tournament=3)
    pop = tell_all(learner, lambda g: ev(g.value))
    replica = np.random.default_rng()
    replica.bit_generator.state = learner.rng.bit_generator.state
    winners = tournament(keys([g.value for g in pop]), replica, 8, 3)
    offspring = learner.ask()
    assert [o.value for o in offspring] == [pop[w].value - 1 for w in winners]


@pytest.mark.parametrize("policy", ["value_at_stop", "rank_below_completed"])
def test_censoring_policies_in_selection(policy):
    # Individual 0 was stopped with a high partial value, individual 1 completed lower.
    learner = GenerationalEA(Toy, np.random.default_rng(1), population=2, tournament=2,
                             censoring=policy, initial_population=[Toy(0.0), Toy(1.0)])
    batch = learner.ask()
    learner.tell(batch, [ev(10.0, "stopped", eligible=False), ev(1.0)])
    replica = np.random.default_rng()
    replica.bit_generator.state = learner.rng.bit_generator.state
    winners = learner.select()
    for w in winners:
        a = [int(x) for x in replica.integers(0, 2, size=2)]
        if policy == "value_at_stop":
            assert w == (1 if a == [1, 1] else 0)
        else:
            assert w == (0 if a == [0, 0] else 1)


def test_rank_keys_order_failed_last_and_stopped_by_policy():
    recs = [
        {"fitness": 100.0, "outcome": "failed"},
        {"fitness": 9.0, "outcome": "stopped"},
        {"fitness": 3.0, "outcome": "completed"},
        {"fitness": 2.0, "outcome": "terminated"},
        {"fitness": 5.0, "outcome": "stopped"},
    ]

    def order(policy: str, sign: float = 1.0) -> list[int]:
        return sorted(range(5), key=lambda i: rank_key(recs[i], policy, sign), reverse=True)

    assert order("value_at_stop") == [1, 4, 2, 3, 0]
    assert order("rank_below_completed") == [2, 3, 1, 4, 0]
    assert order("rank_below_completed", -1.0) == [3, 2, 4, 1, 0]  # minimising
    with pytest.raises(LearnerError):
        GenerationalEA(Toy, np.random.default_rng(0), censoring="drop")


def test_best_ignores_gesp_stops_and_failures_but_not_eligible_stops():
    learner = GenerationalEA(Toy, np.random.default_rng(0), population=4, tournament=2,
                             initial_population=[Toy(0), Toy(1), Toy(2), Toy(3)])
    batch = learner.ask()
    learner.tell(batch, [ev(50.0, "stopped", eligible=False), ev(float("inf"), "failed", False),
                         ev(7.0, "stopped", eligible=True), ev(6.0)])
    genome, fitness = learner.best
    assert genome is batch[2] and fitness == 7.0
    assert learner.best_record["outcome"] == "stopped"


def test_ask_is_idempotent_and_tell_checks_the_batch():
    learner = GenerationalEA(Toy, np.random.default_rng(0), population=3, generations=1)
    with pytest.raises(LearnerError):
        learner.tell([], [])
    a = learner.ask()
    assert learner.ask() == a and all(x is y for x, y in zip(a, learner.ask(), strict=True))
    with pytest.raises(LearnerError):
        learner.tell([Toy(1.0)] * 3, [ev(1.0)] * 3)
    with pytest.raises(LearnerError):
        learner.tell(a, [ev(1.0)] * 2)
    learner.tell(a, [ev(1.0)] * 3)
    tell_all(learner, lambda g: ev(g.value))
    assert learner.done
    with pytest.raises(LearnerError):
        learner.ask()


# -- checkpoints and determinism ---------------------------------------------------------------
def body_fitness(g: LSystemGenome) -> Evaluation:
    body = g.decode()
    f = len(body.nodes) + sum(o.amplitude for o in body.oscillators)
    outcome = "stopped" if len(body.nodes) < 3 else "completed"
    return ev(f, outcome, eligible=outcome != "stopped")


def trajectory(learner: GenerationalEA, generations: int) -> list[str]:
    out = []
    for _ in range(generations):
        batch = learner.ask()
        out.append(json.dumps([g.to_dict() for g in batch]))
        learner.tell(batch, [body_fitness(g) for g in batch])
    return out


@pytest.mark.parametrize("between_ask_and_tell", [False, True])
def test_state_dict_round_trip_continues_identically(between_ask_and_tell):
    def make(seed: int = 7) -> GenerationalEA:
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        return GenerationalEA(LSystemGenome, rng, population=12, tournament=4,
                              censoring="rank_below_completed")

    a = make()
    trajectory(a, 2)
    if between_ask_and_tell:
        a.ask()
    state = json.loads(json.dumps(a.state_dict(), allow_nan=False))
    b = make(seed=999)  # a different seed: everything must come from the state
    b.load_state_dict(state)
    assert trajectory(a, 3) == trajectory(b, 3)
    assert a.best[1] == b.best[1] and a.best[0] == b.best[0]


def test_same_seed_same_run_and_different_seed_different_run():
    def run(seed: int) -> list[str]:
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        return trajectory(GenerationalEA(LSystemGenome, rng, population=10), 3)

    assert run(5) == run(5)
    assert run(5) != run(6)


def test_state_with_custom_genome_kind(monkeypatch):
    monkeypatch.setitem(GENOMES, "toy", Toy)
    a = GenerationalEA(Toy, np.random.default_rng(0), population=5)
    tell_all(a, lambda g: ev(g.value if g.value != 3 else float("-inf"), "failed", False))
    b = GenerationalEA(Toy, np.random.default_rng(1), population=5)
    b.load_state_dict(json.loads(json.dumps(a.state_dict(), allow_nan=False)))
    assert [g.value for g in a.ask()] == [g.value for g in b.ask()]
