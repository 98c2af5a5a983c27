"""L-System genome: decoding order and limits, mutation rates (binomial tolerances), quirks,
immutability and exact JSON round trips."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gesp_evo.encodings import LSystemGenome, genome_from_dict
from gesp_evo.encodings.lsystem import N_SYMBOLS, SYMBOL_KINDS, expand_rules
from gesp_evo.environments.modular2d.body import NODE_LIMIT, ModuleParams, Oscillator


def within_binomial(k: int, n: int, p: float, z: float = 4.0) -> bool:
    """``k`` successes in ``n`` trials is within ``z`` standard deviations of ``n*p``."""
    return abs(k - n * p) <= z * math.sqrt(n * p * (1 - p))


def mid_genome(**settings) -> LSystemGenome:
    """A genome with every parameter well inside its limits, so any step changes its value."""
    modules = tuple(
        ModuleParams("rect", width=0.75, height=0.75, angle=math.pi / 2)
        if SYMBOL_KINDS[i] == "rect"
        else ModuleParams("circle", radius=0.375, angle=math.pi)
        for i in range(N_SYMBOLS)
    )
    oscs = tuple(Oscillator(0.5, 0.0, 0.0, 0.0) for _ in range(N_SYMBOLS))
    rules = ((("left", 1),),) + ((),) * 3 + ((("top", 0),),) + ((),) * 3
    return LSystemGenome(modules, oscs, rules, **settings)


# -- decoding ---------------------------------------------------------------------------------
def test_expansion_stops_when_index_exceeds_40_and_flattening_keeps_41():
    # Symbol 0 spawns three copies of itself: after 3 passes 40 nodes (index 39); in pass 4
    # only the first leaf reached depth first is expanded (39 <= 40), then the index is 42.
    rules = [(("left", 0), ("right", 0), ("top", 0))] + [()] * 7
    flat = expand_rules(rules)
    assert len(flat) == NODE_LIMIT
    depths = [0] * len(flat)
    for i, (_, parent, _) in enumerate(flat[1:], start=1):
        depths[i] = depths[parent] + 1
    assert max(depths) == 4
    assert [i for i, d in enumerate(depths) if d == 4] == [4, 5, 6]  # pre-order: root,L,LL,LLL
    assert [site for _, _, site in flat[:7]] == [None, "left", "left", "left", "left", "right",
                                                 "top"]


def test_expansion_order_and_symbol_sharing():
    # 0 -> [left:4 (circle), top:1]; 1 -> [right:1]: a chain of 1s grows one per pass.
    rules = [(("left", 4), ("top", 1)), (("right", 1),)] + [()] * 6
    g = LSystemGenome(mid_genome().modules, mid_genome().oscillators, rules)
    body = g.decode()
    assert len(body.nodes) == 1 + 1 + 7  # root, the circle, 7 nodes of symbol 1 (depth 1..7)
    assert body.depth() == 7
    assert body.nodes[1].module.kind == "circle" and body.nodes[1].oscillator == 4
    assert all(n.oscillator == 1 for n in body.nodes[2:])
    assert body.oscillators == g.oscillators
    assert [n.parent for n in body.nodes] == [-1, 0, 0, 2, 3, 4, 5, 6, 7]


@pytest.mark.parametrize("quirks", [False, True])
def test_decode_is_deterministic_and_within_limits(quirks):
    rng = np.random.default_rng(11)
    for _ in range(40):
        g = LSystemGenome.random(rng, original_quirks=quirks)
        for _ in range(5):
            g = g.mutate(rng)
            body = g.decode()
            assert len(body.nodes) <= NODE_LIMIT
            assert body.depth() <= 7
            again = LSystemGenome.from_dict(json.loads(json.dumps(g.to_dict()))).decode()
            assert again.to_dict() == body.to_dict()


# -- mutation -----------------------------------------------------------------------------------
def test_mutation_rates_match_the_stated_probabilities():
    rng = np.random.default_rng(2024)
    g = mid_genome()
    n = 2000
    shape_changes = osc_changes = 0
    rule_changes_one = rule_changes_empty = 0
    for _ in range(n):
        child = g.mutate(rng)
        for a, b in zip(g.modules, child.modules, strict=True):
            fields = ("width", "height", "angle") if a.kind == "rect" else ("radius", "angle")
            shape_changes += sum(getattr(a, f) != getattr(b, f) for f in fields)
        for a, b in zip(g.oscillators, child.oscillators, strict=True):
            osc_changes += sum(
                getattr(a, f) != getattr(b, f)
                for f in ("amplitude", "phase", "frequency", "offset")
            )
        rule_changes_one += child.rules[0] != g.rules[0]
        rule_changes_empty += sum(child.rules[i] != () for i in (1, 2, 3, 5, 6, 7))
    # 4 rectangles x 3 + 4 circles x 2 shape parameters, 8 x 4 oscillator parameters.
    assert within_binomial(shape_changes, 20 * n, 0.01)
    assert within_binomial(osc_changes, 32 * n, 0.01)
    # A rule with one child changes on an add or a remove, unless the remove undoes the add
    # (probability 1/2 when both happen).
    p_one = 0.01 * 0.99 + 0.99 * 0.01 + 0.01 * 0.01 * 0.5
    assert within_binomial(rule_changes_one, n, p_one)
    # An empty rule changes only on an add not undone by the remove that follows it.
    assert within_binomial(rule_changes_empty, 6 * n, 0.01 * 0.99)


def test_mutation_steps_have_the_stated_sigmas():
    rng = np.random.default_rng(5)
    g = mid_genome(morph_rate=1.0, ctrl_rate=1.0)
    widths, angles, freqs = [], [], []
    for _ in range(3000):
        c = g.mutate(rng)
        widths.append(c.modules[0].width - 0.75)
        angles.append(c.modules[4].angle - math.pi)
        freqs.append(c.oscillators[0].frequency)
    # Clamping trims the tails slightly; the centre of the distribution is untouched.
    assert np.std(widths) == pytest.approx(0.1, rel=0.1)
    assert np.std(angles) == pytest.approx(0.1 * math.pi, rel=0.1)
    assert np.std(freqs) == pytest.approx(0.01, rel=0.1)
    assert abs(np.mean(widths)) < 0.01


def test_mutation_clamps_and_never_changes_the_parent():
    rng = np.random.default_rng(0)
    g = LSystemGenome.random(rng, original_quirks=True)
    before = json.dumps(g.to_dict())
    child = g.mutate(rng)
    assert json.dumps(g.to_dict()) == before
    # The original's 0.2-wide boxes are lifted to the 0.5 limit by the first mutation.
    assert g.modules[0].width == 0.2 and child.modules[0].width == 0.5
    for m, o in zip(child.modules, child.oscillators, strict=True):
        assert abs(o.offset) <= m.angle / 2 + 1e-12


def test_default_random_genomes_already_respect_the_limits():
    g = LSystemGenome.random(np.random.default_rng(1))
    assert all(m.width == 0.5 for m in g.modules[:4])
    assert all(abs(o.offset) <= m.angle / 2 for m, o in zip(g.modules, g.oscillators,
                                                             strict=True))


def test_quirks_double_and_mutate_twice():
    # sigma ~ 0 isolates the arithmetic: intended x + N(0, s) leaves x; the original's
    # x += gauss(x, s) doubles it, and with each module mutated twice 0.2 becomes 0.8.
    base = mid_genome(ctrl_rate=1.0, morph_rate=0.0, sigma=1e-12)
    osc = tuple(Oscillator(0.2, 0.1, 0.02, 0.1) for _ in range(N_SYMBOLS))
    rules = ((("left", 1),),) + ((),) * 7  # circles hold no children under the quirks
    intended = LSystemGenome(base.modules, osc, rules, 0.0, 1.0, 1e-12, False)
    quirky = LSystemGenome(base.modules, osc, rules, 0.0, 1.0, 1e-12, True)
    rng = np.random.default_rng(3)
    a = intended.mutate(rng).oscillators[0]
    b = quirky.mutate(rng).oscillators[0]
    assert a.amplitude == pytest.approx(0.2) and a.phase == pytest.approx(0.1)
    assert b.amplitude == pytest.approx(0.8)
    assert b.phase == pytest.approx(0.4)
    assert b.frequency == pytest.approx(0.08)
    assert b.offset == pytest.approx(0.4)


def test_quirks_limit_rule_growth_and_keep_circles_leaves():
    rng = np.random.default_rng(9)
    g = LSystemGenome.random(rng, original_quirks=True, morph_rate=0.5)
    assert all(g.rules[i] == () for i in range(4, 8))
    longest_grown = 0
    for _ in range(300):
        child = g.mutate(rng)
        for i in range(8):
            if len(child.rules[i]) > len(g.rules[i]):
                longest_grown = max(longest_grown, len(child.rules[i]))
        assert all(child.rules[i] == () for i in range(4, 8))
        g = child
    assert longest_grown == 2  # grows only while it has fewer than 2 children
    # Intended operator: rules reach 3 children and circles branch.
    g = LSystemGenome.random(rng, morph_rate=0.5)
    sizes = set()
    circle_children = 0
    for _ in range(300):
        g = g.mutate(rng)
        sizes |= {len(r) for r in g.rules}
        circle_children += sum(len(g.rules[i]) for i in range(4, 8))
    assert 3 in sizes
    assert circle_children > 0
    with pytest.raises(ValueError):
        LSystemGenome(g.modules, g.oscillators, ((),) * 4 + ((("top", 0),),) + ((),) * 3,
                      original_quirks=True)


# -- serialisation ------------------------------------------------------------------------------
def test_json_round_trip_is_exact():
    rng = np.random.default_rng(77)
    for quirks in (False, True):
        g = LSystemGenome.random(rng, original_quirks=quirks)
        for _ in range(3):
            g = g.mutate(rng)
        text = json.dumps(g.to_dict())
        back = genome_from_dict(json.loads(text))
        assert isinstance(back, LSystemGenome)
        assert back == g
        assert json.dumps(back.to_dict()) == text
        assert back.mutate(np.random.default_rng(1)) == g.mutate(np.random.default_rng(1))


def test_from_dict_rejects_typos():
    d = LSystemGenome.random(np.random.default_rng(0)).to_dict()
    d["sigmma"] = 0.2
    with pytest.raises(ValueError, match="sigmma"):
        LSystemGenome.from_dict(d)
