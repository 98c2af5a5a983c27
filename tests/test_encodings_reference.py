"""The reference generator rebuilds the original's seed-2 initial population: tree sizes and
(after build-time pruning) body and joint counts match the original simulator's CSV."""

from __future__ import annotations

import csv
import random
from pathlib import Path

import pytest

from gesp_evo.encodings.pruning import built_counts
from gesp_evo.encodings.reference import reference_initial_population

DATA = Path(__file__).parent / "data" / "reference_initpop_seed2.csv"


@pytest.fixture(scope="module")
def rows() -> list[dict[str, str]]:
    with DATA.open() as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def population():
    return reference_initial_population(2, 30)


def test_tree_sizes_match_the_original(rows, population):
    assert len(rows) == 30 and all(r["seed"] == "2" for r in rows)
    got = [len(g.decode().nodes) for g in population]
    assert got == [int(r["n_tree_nodes"]) for r in rows]


def test_pruned_counts_match_with_the_pure_helper(rows, population):
    got = [built_counts(g.decode()) for g in population]
    assert got == [(int(r["n_bodies"]), int(r["n_joints"])) for r in rows]
    # Float32 read-back of parent poses does not matter for these robots.
    assert got == [built_counts(g.decode(), float32=False) for g in population]


def test_pruned_counts_match_with_the_worlds_builder(rows, population):
    from gesp_evo.environments.modular2d.env import body_counts

    for g, r in zip(population, rows, strict=True):
        assert body_counts(g.decode()) == {
            k: int(r[k]) for k in ("n_tree_nodes", "n_bodies", "n_joints")
        }


def test_documented_individuals(population):
    # The original's seed-2 individuals #0-#5 have 5, 1, 8, 21, 2 and 15 bodies.
    assert [built_counts(g.decode())[0] for g in population[:6]] == [5, 1, 8, 21, 2, 15]


def test_shared_module_list_and_unclamped_boxes(population):
    first = population[0]
    assert all(g.oscillators == first.oscillators for g in population)
    assert all(g.modules == first.modules for g in population)
    assert all(m.width == 0.2 and m.height == 0.8 for m in first.modules[:4])
    assert all(g.original_quirks for g in population)
    # Offsets come from U(-pi, pi), unclamped; circles are leaves in the original.
    assert all(g.rules[i] == () for g in population for i in range(4, 8))


def test_uses_a_private_rng_and_is_repeatable():
    state = random.getstate()
    a = reference_initial_population(2, 5)
    assert random.getstate() == state
    assert a == reference_initial_population(2, 5)
    assert a != reference_initial_population(3, 5)
