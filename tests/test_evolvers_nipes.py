"""NIPES (novelty + IPOP-CMA-ES, docs/nipes.md) and its novelty archive."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from gesp_evo.errors import LearnerError
from gesp_evo.evolvers.nipes import FITNESS_STAGNATION_STD, NIPES
from gesp_evo.evolvers.novelty import NoveltyArchive, effective_k, knn_sparseness

ROOT = Path(__file__).resolve().parents[1]


def ev(f, outcome="completed", eligible=True, descriptor=None, steps=300):
    return SimpleNamespace(fitness=f, outcome=outcome, eligible=eligible, steps=steps,
                           descriptor=None if descriptor is None else np.asarray(descriptor))


def grid_eval(x: np.ndarray) -> SimpleNamespace:
    """A stand-in for the arena: the 'visited cells' are the positive entries of x[:64]."""
    d = (x[:64] > 0).astype(np.float32)
    return ev(float(d.mean()), descriptor=d)


# -- novelty archive -------------------------------------------------------------------------
def test_knn_sparseness_exact_values():
    archive = np.array([[0.0, 0.0], [3.0, 4.0]])
    pop = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]
    # p0: archive 0, 5; population: itself and its twin count 1.0, p1 is at 1 -> [0, 1, 1, 1, 5]
    # p1: archive 1, sqrt(20); population 1 (p0), 1.0 (itself), 1 (p2) -> [1, 1, 1, 1, 4.47]
    assert knn_sparseness(pop, archive, k=2).tolist() == [0.5, 1.0, 0.5]
    assert knn_sparseness(pop, archive, k=3) == pytest.approx([2 / 3, 1.0, 2 / 3])
    # 5 distances each: more than k + 1 are needed, else novelty is 0 for everyone
    assert knn_sparseness(pop, archive, k=4).tolist() == [0.0, 0.0, 0.0]
    # a missing descriptor (failed evaluation) gets 0 and is nobody's neighbour
    got = knn_sparseness([[0.0, 0.0], None, [1.0, 0.0]], archive, k=2)
    assert got.tolist() == [0.5, 0.0, 1.0]
    assert knn_sparseness([None, None], archive, k=1).tolist() == [0.0, 0.0]


def test_binary_grids_are_sqrt_hamming_apart():
    a = np.zeros(64)
    b = a.copy()
    b[[3, 9, 17, 40]] = 1.0  # 4 cells differ -> distance 2
    archive = np.vstack([b, b])
    # a: archive 2, 2; itself 1.0 -> [1, 2, 2]; k = 1 -> 1.0; with only 3 distances k = 2 gives 0
    assert knn_sparseness([a], archive, k=1).tolist() == [1.0]
    assert knn_sparseness([a], np.vstack([b, b, b]), k=2).tolist() == [1.5]


def test_effective_k():
    assert effective_k(15, 10) == 5
    assert effective_k(15, 15) == 7
    assert effective_k(15, 20) == 15
    assert effective_k(3, 2) == 1


def test_archive_insertion_rule_and_its_random_draws():
    rng = np.random.default_rng(5)
    arch = NoveltyArchive(rng, k=2, novelty_threshold=0.9, adding_prob=0.4)
    before = rng.bit_generator.state
    assert arch.update([[1.0], [2.0]], [1.5, 0.95]) == [True, True]
    assert rng.bit_generator.state == before  # above the threshold: no draw at all
    assert len(arch) == 2
    pop = [[float(i)] for i in range(8)]
    nov = [0.5, 2.0, 0.1, 0.9, 0.0, 3.0, 0.3, 0.2]
    replica = np.random.default_rng(5)
    expected = [n > 0.9 or replica.random() < 0.4 for n in nov]  # short-circuit, like C++'s ||
    assert arch.update(pop, nov) == expected
    assert rng.bit_generator.state == replica.bit_generator.state
    kept = [p for p, e in zip(pop, expected, strict=True) if e]
    assert arch.descriptors.tolist() == [[1.0], [2.0]] + kept
    assert arch.update([None], [5.0]) == [False]  # no descriptor, never archived
    never = NoveltyArchive(np.random.default_rng(0), adding_prob=0.0)
    always = NoveltyArchive(np.random.default_rng(0), adding_prob=1.0)
    assert never.update([[0.0], [1.0]], [0.9, 0.2]) == [False, False]
    assert always.update([[0.0], [1.0]], [0.9, 0.2]) == [True, True]
    clone = NoveltyArchive(np.random.default_rng(0))
    clone.load_state_dict(json.loads(json.dumps(arch.state_dict())))
    assert np.array_equal(clone.descriptors, arch.descriptors)
    with pytest.raises(ValueError, match="entries"):
        arch.update([[1.0, 2.0]], [5.0])


# -- NIPES -----------------------------------------------------------------------------------
def drive(learner: NIPES, gens: int, evaluate=grid_eval) -> list[np.ndarray]:
    asked = []
    for _ in range(gens):
        xs = learner.ask()
        asked.append(np.array(xs))
        learner.tell(xs, [evaluate(x) for x in xs])
    return asked


def test_deterministic_from_one_seed_without_global_rng():
    before = np.random.get_state()[1].copy()  # noqa: NPY002  (checking it is untouched)
    a, b = NIPES(80, np.random.default_rng(1)), NIPES(80, np.random.default_rng(1))
    xa, xb = drive(a, 6), drive(b, 6)
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    assert all(np.array_equal(p, q) for p, q in zip(xa, xb, strict=True))
    assert np.array_equal(a.archive.descriptors, b.archive.descriptors) and len(a.archive) > 0
    assert np.all(np.abs(a.x0) <= 1.0)  # x0 ~ U[-1, 1]
    c = NIPES(80, np.random.default_rng(2))
    assert not np.array_equal(drive(c, 1)[0], xa[0])
    assert a.ask()[0] is not a.ask()[0] and np.array_equal(a.ask()[0], a.ask()[0])  # idempotent


def test_novelty_weight_decays_and_fitness_stagnation_restarts_with_double_population():
    learner = NIPES(12, np.random.default_rng(0), popsize=6)
    x0 = learner.x0.copy()

    def flat(x):  # constant fitness, distinct descriptors (no descriptor stagnation)
        return ev(0.5, descriptor=x)

    weights = []
    for _ in range(20):
        assert len(learner.ask()) == 6 and learner.restarts == 0
        weights.append(learner.novelty_weight)
        drive(learner, 1, flat)
    assert weights == pytest.approx([1.0 - 0.05 * g for g in range(20)])
    # 20 equal generation bests: std 0 <= 0.05 -> restart, lambda 6 -> 12, r back to 1
    assert learner.restarts == 1 and learner.restart_log == [(20, "fitness stagnation")]
    assert learner.popsize == 12 and len(learner.ask()) == 12
    assert learner.novelty_weight == 1.0 and learner.history == []
    assert np.allclose(learner._es.mean, x0)  # the first restart re-centres on x0
    for _ in range(20):
        drive(learner, 1, flat)
    assert learner.restarts == 2 and learner.popsize == 24
    assert not np.allclose(learner._es.mean, x0)  # later restarts draw a new U[-1, 1] mean
    assert np.all(np.abs(learner._es.mean) <= 1.0)


def test_no_restart_while_the_best_keeps_moving_and_descriptor_stagnation():
    learner = NIPES(12, np.random.default_rng(0), popsize=6)
    for g in range(25):  # generation best climbs 0.1 per generation: std > 0.05
        xs = learner.ask()
        learner.tell(xs, [ev(0.1 * g + 0.01 * i, descriptor=x) for i, x in enumerate(xs)])
    assert learner.restarts == 0 and FITNESS_STAGNATION_STD == 0.05
    same = NIPES(12, np.random.default_rng(0), popsize=6)
    xs = same.ask()  # every candidate visited the same cells
    same.tell(xs, [ev(0.1 * i, descriptor=np.ones(64)) for i in range(6)])
    assert same.restart_log == [(1, "descriptor stagnation")] and same.popsize == 12


def test_without_descriptors_ties_do_not_restart():
    # no descriptors: novelty is 0, so with r = 1 every value ties; that is not convergence
    learner = NIPES(5, np.random.default_rng(0), popsize=6)
    for g in range(15):
        xs = learner.ask()
        learner.tell(xs, [ev(-float(np.sum(x**2)) + g) for x in xs])
    assert learner.restarts == 0 and learner.popsize == 6 and len(learner.archive) == 0


def test_best_is_never_an_ineligible_or_failed_evaluation():
    learner = NIPES(10, np.random.default_rng(0), popsize=4)
    xs = learner.ask()
    evs = [ev(0.2, descriptor=np.zeros(3)),
           ev(0.9, "stopped", False, descriptor=np.ones(3), steps=70),  # GESP cut it short
           ev(-math.inf, "failed", False),  # no descriptor: must not crash
           ev(0.1, descriptor=np.full(3, 0.5))]
    learner.tell(xs, evs)
    vec, f = learner.best
    assert f == 0.2 and np.array_equal(vec, xs[0])
    xs = learner.ask()
    learner.tell(xs, [ev(-math.inf, "failed", False)] * 4)  # a whole generation failed
    assert learner.best[1] == 0.2
    with pytest.raises(LearnerError):
        learner.tell(xs, [ev(0.0)] * 4)  # no pending ask


def test_state_dict_round_trip_continues_identically():
    a = NIPES(70, np.random.default_rng(3), popsize=6, stagnation_length=3)
    drive(a, 2, lambda x: ev(0.25, descriptor=(x[:64] > 0).astype(float)))
    state = json.loads(json.dumps(a.state_dict()))  # strict JSON
    b = NIPES(70, np.random.default_rng(99), popsize=6, stagnation_length=3)
    b.load_state_dict(state)
    xa = drive(a, 6, lambda x: ev(0.25, descriptor=(x[:64] > 0).astype(float)))
    xb = drive(b, 6, lambda x: ev(0.25, descriptor=(x[:64] > 0).astype(float)))
    assert a.restarts >= 2 and a.restart_log == b.restart_log  # restarts inside the continuation
    assert all(np.array_equal(p, q) for p, q in zip(xa, xb, strict=True))
    assert np.array_equal(a.archive.descriptors, b.archive.descriptors)
    pending = a.ask()
    c = NIPES(70, np.random.default_rng(7), popsize=6)
    c.load_state_dict(json.loads(json.dumps(a.state_dict())))  # checkpoint between ask and tell
    assert all(np.array_equal(p, q) for p, q in zip(pending, c.ask(), strict=True))


def test_ranking_value_mixes_fitness_and_novelty_and_respects_censoring():
    recs = [{"fitness": 0.25, "outcome": "completed", "eligible": True, "steps": 300}]
    learner = NIPES(4, np.random.default_rng(0))
    # v = (1 - r)(1 - f) + r(1 - novelty), minimised (docs/nipes.md, step 5)
    assert learner.cma_values(recs, [2.0], 0.5) == [pytest.approx(0.5 * 0.75 + 0.5 * (1 - 2.0))]
    assert learner.cma_values(recs, [2.0], 1.0) == [pytest.approx(-1.0)]
    assert learner.cma_values(recs, [2.0], 0.0) == [pytest.approx(0.75)]
    mixed = [
        {"fitness": 0.2, "outcome": "completed", "eligible": True, "steps": 300},
        {"fitness": 0.9, "outcome": "stopped", "eligible": False, "steps": 80},
        {"fitness": -math.inf, "outcome": "failed", "eligible": False, "steps": 5},
        {"fitness": 0.5, "outcome": "stopped", "eligible": False, "steps": 90},
    ]
    nov = [0.0, 0.0, 0.0, 0.0]
    v = learner.cma_values(mixed, nov, 0.0)  # value_at_stop: the partial 0.9 is the best
    assert v[:2] + v[3:] == pytest.approx([0.8, 0.1, 0.5]) and v[2] > max(v[:2] + v[3:])
    strict = NIPES(4, np.random.default_rng(0), censoring="rank_below_completed")
    w = strict.cma_values(mixed, nov, 0.0)
    assert w[0] < w[1] < w[3] < w[2]  # stopped below every completed; failed last
    w1 = strict.cma_values(mixed, [0.0, 3.0, 0.0, 1.0], 1.0)  # even when far more novel
    assert w1[0] < w1[1] < w1[3] < w1[2]
    minimise = NIPES(4, np.random.default_rng(0), direction="minimize")
    assert minimise.cma_values(mixed[:2], [0.0, 0.0], 0.0) == pytest.approx([1.2, 1.9])
    with pytest.raises(LearnerError):
        NIPES(4, np.random.default_rng(0), censoring="drop")


def test_rank_below_completed_changes_what_cma_es_learns():
    def run(censoring):
        learner = NIPES(8, np.random.default_rng(4), popsize=6, censoring=censoring,
                        novelty_ratio=0.0)
        for _ in range(4):
            xs = learner.ask()
            # the better half (by x[0]) looks best only because it was cut short
            learner.tell(xs, [ev(float(x[0]), "stopped" if x[0] > 0 else "completed", x[0] <= 0,
                                 descriptor=x) for x in xs])
        return np.asarray(learner._es.mean)

    assert run("value_at_stop")[0] > run("rank_below_completed")[0]


@pytest.mark.slow
def test_end_to_end_arena_run_writes_a_store(tmp_path):
    from gesp_evo.cli import main
    from gesp_evo.experiment.store import Store

    out = tmp_path / "run"
    assert main(["run", str(ROOT / "configs/arena/obstacles_nipes_gesp.yaml"), "--set",
                 "budget.steps=1500", "--out", str(out), "--quiet"]) == 0
    store = Store.open(out / "run.db")
    try:
        cols = store.evaluations()
        gen, state = store.last_checkpoint()
        assert store.meta()["status"] == "done"
    finally:
        store.close()
    assert len(cols["fitness"]) >= 10 and int(cols["steps"].sum()) >= 1500
    assert cols["outcome"][0] == "completed"  # the first evaluation sets GESP's reference
    assert state["learner"]["learner"] == "nipes" and state["learner"]["popsize"] == 10
    assert len(state["learner"]["archive"]["shape"]) == 2
