"""Direct and CPPN genomes: limits, determinism, immutability, mutation rates, round trips."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gesp_evo.encodings import CPPNGenome, DirectGenome, genome_from_dict
from gesp_evo.encodings.cppn import FIRST_HIDDEN
from gesp_evo.encodings.direct import DirectNode
from gesp_evo.environments.modular2d.body import NODE_LIMIT, ModuleParams, Oscillator


def within_binomial(k: int, n: int, p: float, z: float = 4.0) -> bool:
    return abs(k - n * p) <= z * math.sqrt(n * p * (1 - p))


@pytest.mark.parametrize("cls", [DirectGenome, CPPNGenome])
def test_limits_determinism_and_round_trip(cls):
    rng = np.random.default_rng(123)
    for _ in range(15):
        g = cls.random(rng)
        for _ in range(15):
            parent_json = json.dumps(g.to_dict())
            child = g.mutate(rng)
            assert json.dumps(g.to_dict()) == parent_json  # mutate never works in place
            g = child
            body = g.decode()
            assert len(body.nodes) <= NODE_LIMIT
            assert body.depth() <= 7
            assert g.decode().to_dict() == body.to_dict()
            text = json.dumps(g.to_dict())
            back = genome_from_dict(json.loads(text))
            assert back == g and json.dumps(back.to_dict()) == text
            assert back.decode().to_dict() == body.to_dict()


def test_direct_growth_respects_limits_under_heavy_mutation():
    rng = np.random.default_rng(4)
    g = DirectGenome.random(rng, morph_rate=3.0)  # adds at almost every free site
    deepest = biggest = 0
    for _ in range(60):
        g = g.mutate(rng)
        body = g.decode()
        deepest = max(deepest, body.depth())
        biggest = max(biggest, len(body.nodes))
    assert biggest <= NODE_LIMIT and deepest <= 7
    assert biggest >= 20  # the limits, not a lack of growth, are what bound it


def test_direct_per_node_oscillators_and_root_mutation_rate():
    root = DirectNode(ModuleParams("rect", width=0.75, height=0.75, angle=1.5),
                      Oscillator(0.5, 0.0, 0.0, 0.0))
    g = DirectGenome((root,), morph_rate=0.2, ctrl_rate=0.1)
    rng = np.random.default_rng(8)
    n = 3000
    width = amp = 0
    for _ in range(n):
        c = g.mutate(rng)
        width += c.nodes[0].module.width != 0.75
        amp += c.nodes[0].oscillator.amplitude != 0.5
    assert within_binomial(width, n, 0.2)
    assert within_binomial(amp, n, 0.1)
    body = DirectGenome.random(np.random.default_rng(2)).decode()
    assert [nd.oscillator for nd in body.nodes] == list(range(len(body.nodes)))


def test_cppn_stays_acyclic_and_grows():
    rng = np.random.default_rng(6)
    g = CPPNGenome.random(rng, add_node_rate=0.5, add_conn_rate=0.8)
    for _ in range(80):
        g = g.mutate(rng)
    hidden = [n for n in g.nodes if n.id >= FIRST_HIDDEN]
    assert len(hidden) > 10
    assert {n.activation for n in hidden} <= {"sin", "tanh", "gauss"}
    g.activate((0.1, 0.2, 0.3))  # a cycle would have raised at construction
    out = g.activate((0.1, 0.2, 0.3))
    assert len(out) == 10 and all(math.isfinite(v) for v in out)


def test_cppn_decode_follows_its_outputs():
    g = CPPNGenome.random(np.random.default_rng(0))
    # Output 0 driven hard positive by the bias: every site of every node grows a child.
    conns = tuple(
        type(c)(c.source, c.target, 5.0 if (c.target == 4 and c.source == 3) else 0.0)
        for c in g.connections
    )
    nodes = tuple(type(n)(n.id, "tanh" if n.id == 4 else n.activation, 0.0) for n in g.nodes)
    full = CPPNGenome(nodes, conns)
    body = full.decode()
    assert len(body.nodes) == NODE_LIMIT
    # Output 0 strongly negative: only the root.
    conns = tuple(type(c)(c.source, c.target, -c.weight) for c in conns)
    assert len(CPPNGenome(nodes, conns).decode().nodes) == 1


def test_cppn_rejects_cycles():
    g = CPPNGenome.random(np.random.default_rng(0))
    g = g.mutate(np.random.default_rng(1))
    d = g.to_dict()
    d["nodes"].append([FIRST_HIDDEN + 50, "sin", 0.0])
    d["nodes"].append([FIRST_HIDDEN + 51, "sin", 0.0])
    d["connections"] += [[FIRST_HIDDEN + 50, FIRST_HIDDEN + 51, 1.0, True],
                         [FIRST_HIDDEN + 51, FIRST_HIDDEN + 50, 1.0, True]]
    with pytest.raises(ValueError, match="cycle"):
        CPPNGenome.from_dict(d)


def _activate_by_definition(g: CPPNGenome, inputs: tuple[float, float, float]) -> list[float]:
    """The network evaluated from its definition: every node in topological order, its bias
    plus the weighted sum of its enabled inputs (summed left to right in connection order,
    from 0.0), then its activation."""
    functions = {"sin": math.sin, "tanh": math.tanh, "gauss": lambda x: math.exp(-x * x)}
    values = {i: float(v) for i, v in enumerate(inputs)}
    values[3] = 1.0  # the bias input
    nodes = {n.id: n for n in g.nodes}
    for i in g._topological_order():
        terms = [c.weight * values.get(c.source, 0.0) for c in g.connections
                 if c.enabled and c.target == i]
        total = 0.0
        for term in terms:
            total += term
        values[i] = functions[nodes[i].activation](nodes[i].bias + total)
    return [values[4 + k] for k in range(10)]


def test_cppn_outputs_equal_the_network_evaluated_from_its_definition_bit_for_bit():
    rng = np.random.default_rng(12)
    g = CPPNGenome.random(rng, add_node_rate=0.5, add_conn_rate=0.8, toggle_rate=0.2)
    queries = [tuple(float(v) for v in rng.uniform(-2, 2, 3)) for _ in range(20)]
    disabled = 0
    for _ in range(60):
        g = g.mutate(rng)
        disabled += any(not c.enabled for c in g.connections)
        for q in queries:
            assert g.activate(q) == _activate_by_definition(g, q)
    assert disabled and len(g.nodes) > 20  # the case has disabled links and hidden nodes
