"""NEAT genomes: feed-forward networks of any size whose topology evolves (Stanley & Miikkulainen).

The paper's super mario testbed learns its controller with NEAT (after Verma's neat-python
setup). This is the project's own NEAT, not neat-python, for the reason the CPPN encoding gives:
neat-python draws from the global ``random`` module (this project keeps no global random state), keeps a
process-wide node counter and pickles its genomes, so runs could be neither reproduced from a
``SeedSequence`` nor checkpointed as JSON. This module is the genome, its network and its
operators (mutation, crossover, compatibility distance), as ``lsystem`` owns its mutation; the
learner (``gesp_evo.evolvers.neat``) adds speciation and reproduction.

Node ids: inputs ``0 .. n_inputs-1``, outputs ``n_inputs .. n_inputs+n_outputs-1``, hidden nodes
from ``n_inputs + n_outputs`` up. A connection is keyed by its ``(source, target)`` pair, which
is what NEAT's innovation numbers align in crossover (neat-python keys them the same way); the
learner hands out hidden-node ids so the same split in one generation gets the same id. Output
and hidden nodes compute ``act(bias + sum(w * x))``; connections never form a cycle.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from gesp_evo.encodings.base import check_keys
from gesp_evo.errors import EncodingError, LearnerError


def _sigmoid(x: float) -> float:
    # neat-python's steepened sigmoid, 1 / (1 + exp(-5x)), clamped so exp cannot overflow
    z = max(-60.0, min(60.0, 5.0 * x))
    return 1.0 / (1.0 + math.exp(-z))


ACTIVATIONS: dict[str, Callable[[float], float]] = {
    "sigmoid": _sigmoid,
    "relu": lambda x: x if x > 0.0 else 0.0,
    "tanh": math.tanh,
    "identity": lambda x: x,
    "sin": math.sin,
    "gauss": lambda x: math.exp(-5.0 * x * x),
}


@dataclass(frozen=True)
class NodeGene:
    """An output or hidden neuron."""

    id: int
    bias: float = 0.0
    activation: str = "sigmoid"


@dataclass(frozen=True)
class ConnectionGene:
    """A weighted edge ``source -> target``; a disabled one is kept for crossover but ignored."""

    source: int
    target: int
    weight: float
    enabled: bool = True

    @property
    def key(self) -> tuple[int, int]:
        return (self.source, self.target)


def creates_cycle(connections: Sequence[ConnectionGene], source: int, target: int) -> bool:
    """Would adding ``source -> target`` to ``connections`` close a cycle (or a self-loop)?"""
    if source == target:
        return True
    out: dict[int, list[int]] = {}
    for c in connections:
        out.setdefault(c.source, []).append(c.target)
    stack, seen = [target], {target}
    while stack:
        n = stack.pop()
        if n == source:
            return True
        for t in out.get(n, ()):
            if t not in seen:
                seen.add(t)
                stack.append(t)
    return False


@dataclass(frozen=True)
class NEATGenome:
    """A NEAT genome (immutable: variation returns new genomes).

    Args:
        n_inputs, n_outputs: the network's interface (fixed for a run).
        nodes: output nodes first (ids in order), then hidden nodes.
        connections: at most one per ``(source, target)``; sources are inputs or nodes, targets
            are nodes, and the enabled and disabled ones together are acyclic.
    """

    kind: ClassVar[str] = "neat"
    decodes_body: ClassVar[bool] = False  # a controller network, not a body

    n_inputs: int
    n_outputs: int
    nodes: tuple[NodeGene, ...]
    connections: tuple[ConnectionGene, ...]
    _compiled: list[Any] = field(default_factory=list, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", tuple(self.nodes))
        object.__setattr__(self, "connections", tuple(self.connections))
        if self.n_inputs < 1 or self.n_outputs < 1:
            raise EncodingError("neat: needs at least one input and one output")
        ids = [n.id for n in self.nodes]
        first_hidden = self.n_inputs + self.n_outputs
        if ids[: self.n_outputs] != list(range(self.n_inputs, first_hidden)):
            raise EncodingError("neat: the first nodes must be the outputs, in order")
        if len(set(ids)) != len(ids) or any(i < first_hidden for i in ids[self.n_outputs:]):
            raise EncodingError("neat: hidden node ids must be unique and after the outputs")
        for n in self.nodes:
            if n.activation not in ACTIVATIONS:
                raise EncodingError(f"neat: unknown activation {n.activation!r}")
        targets = set(ids)
        keys = set()
        for c in self.connections:
            if c.target not in targets or not (0 <= c.source < self.n_inputs or c.source in targets):
                raise EncodingError(f"neat: connection {c.source}->{c.target} names no node")
            if c.key in keys:
                raise EncodingError(f"neat: duplicate connection {c.source}->{c.target}")
            keys.add(c.key)
        self._order()  # raises on cycles

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def initial(cls, n_inputs: int, n_outputs: int, rng: np.random.Generator, *,
                connection: str = "unconnected", activation: str = "sigmoid",
                weight_stdev: float = 1.0, bias_stdev: float = 1.0) -> NEATGenome:
        """A minimal genome: outputs only, ``unconnected`` or ``full`` (every input to every
        output), weights and biases drawn from ``N(0, stdev)``."""
        if connection not in ("unconnected", "full"):
            raise EncodingError(f"neat: initial connection must be 'unconnected' or 'full', got "
                                f"{connection!r}")
        nodes = tuple(NodeGene(n_inputs + k, float(rng.normal(0.0, bias_stdev)), activation)
                      for k in range(n_outputs))
        conns: tuple[ConnectionGene, ...] = ()
        if connection == "full":
            conns = tuple(ConnectionGene(i, n_inputs + k, float(rng.normal(0.0, weight_stdev)))
                          for k in range(n_outputs) for i in range(n_inputs))
        return cls(n_inputs, n_outputs, nodes, conns)

    @property
    def first_hidden(self) -> int:
        return self.n_inputs + self.n_outputs

    @property
    def max_node_id(self) -> int:
        return max(n.id for n in self.nodes)

    def mutate(self, rng: np.random.Generator) -> NEATGenome:
        """The genome contract's one-call mutation, with default rates and fresh node ids taken
        after this genome's largest (the NEAT learner calls ``mutate_genome`` with its own
        settings and ids shared across a generation)."""
        return mutate_genome(self, rng, MutationSettings(), NodeIds(self.max_node_id + 1))

    # -- network -----------------------------------------------------------------------------
    def _order(self) -> list[int]:
        """Node ids in an order where every node comes after all its sources (Kahn)."""
        if self._compiled:
            return self._compiled[0]
        incoming: dict[int, set[int]] = {n.id: set() for n in self.nodes}
        outgoing: dict[int, list[int]] = {n.id: [] for n in self.nodes}
        for c in self.connections:
            if c.source in incoming:
                incoming[c.target].add(c.source)
                outgoing[c.source].append(c.target)
        ready = [n.id for n in self.nodes if not incoming[n.id]]
        order: list[int] = []
        while ready:
            i = ready.pop(0)
            order.append(i)
            for t in outgoing[i]:
                incoming[t].discard(i)
                if not incoming[t]:
                    ready.append(t)
        if len(order) != len(self.nodes):
            raise EncodingError("neat: the connections contain a cycle")
        self._compiled.append(order)
        return order

    def creates_cycle(self, source: int, target: int) -> bool:
        """Would ``source -> target`` close a cycle (or is it a self-loop)?"""
        return creates_cycle(self.connections, source, target)

    def compile(self) -> list[tuple[int, float, Callable[[float], float], list[tuple[int, float]]]]:
        """``[(node, bias, activation, [(source, weight), ...]), ...]`` in evaluation order."""
        if len(self._compiled) > 1:
            return self._compiled[1]
        by_id = {n.id: n for n in self.nodes}
        incoming: dict[int, list[tuple[int, float]]] = {n.id: [] for n in self.nodes}
        for c in self.connections:
            if c.enabled:
                incoming[c.target].append((c.source, c.weight))
        plan = [(i, by_id[i].bias, ACTIVATIONS[by_id[i].activation], incoming[i])
                for i in self._order()]
        self._compiled.append(plan)
        return plan

    def activate(self, inputs: Sequence[float]) -> list[float]:
        """The outputs for one input vector (deterministic)."""
        if len(inputs) != self.n_inputs:
            raise EncodingError(f"neat: expected {self.n_inputs} inputs, got {len(inputs)}")
        values: dict[int, float] = dict(enumerate(map(float, inputs)))
        for node, bias, act, sources in self.compile():
            total = bias
            for s, w in sources:
                total += w * values[s]
            values[node] = act(total)
        return [values[self.n_inputs + k] for k in range(self.n_outputs)]

    def decode(self) -> NEATGenome:
        """A NEAT genome is its own phenotype (``activate``); there is no body to decode."""
        return self

    # -- (de)serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind, "n_inputs": self.n_inputs, "n_outputs": self.n_outputs,
            "nodes": [[n.id, n.bias, n.activation] for n in self.nodes],
            "connections": [[c.source, c.target, c.weight, c.enabled] for c in self.connections],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> NEATGenome:
        check_keys(d, {"kind", "n_inputs", "n_outputs", "nodes", "connections"}, "neat genome")
        if d.get("kind") != cls.kind:
            raise EncodingError(f"not a neat genome: kind={d.get('kind')!r}")
        try:
            nodes = tuple(NodeGene(int(i), float(b), str(a)) for i, b, a in d["nodes"])
            conns = tuple(ConnectionGene(int(s), int(t), float(w), bool(e))
                          for s, t, w, e in d["connections"])
            return cls(int(d["n_inputs"]), int(d["n_outputs"]), nodes, conns)
        except (KeyError, TypeError, ValueError) as exc:
            raise EncodingError(f"neat genome: {exc}") from None


# -- genome operators (neat-python's DefaultGenome) -------------------------------------------
@dataclass(frozen=True)
class MutationSettings:
    """neat-python's ``DefaultGenome`` mutation parameters (defaults: Verma's Mario config)."""

    conn_add_prob: float = 0.988
    conn_delete_prob: float = 0.146
    node_add_prob: float = 0.25
    node_delete_prob: float = 0.1
    weight_init_stdev: float = 1.0
    weight_mutate_rate: float = 0.46
    weight_mutate_power: float = 0.825
    weight_replace_rate: float = 0.0245
    weight_limit: float = 30.0
    bias_init_stdev: float = 1.0
    bias_mutate_rate: float = 0.0509
    bias_mutate_power: float = 2.093
    bias_replace_rate: float = 0.1
    bias_limit: float = 30.0
    enabled_mutate_rate: float = 0.01
    activation_default: str = "relu"
    activation_options: tuple[str, ...] = ("sigmoid",)
    activation_mutate_rate: float = 0.01

    def __post_init__(self) -> None:
        object.__setattr__(self, "activation_options", tuple(self.activation_options))
        for name in (self.activation_default, *self.activation_options):
            if name not in ACTIVATIONS:
                raise LearnerError(f"neat: unknown activation {name!r}; known: {sorted(ACTIVATIONS)}")


@dataclass
class NodeIds:
    """Hands out hidden-node ids; within one generation the same split gets the same id (the
    role of NEAT's innovation list)."""

    next_id: int
    splits: dict[tuple[int, int], int] = field(default_factory=dict)

    def for_split(self, key: tuple[int, int]) -> int:
        if key not in self.splits:
            self.splits[key] = self.next_id
            self.next_id += 1
        return self.splits[key]


def _float_mutation(x: float, rng: np.random.Generator, rate: float, power: float,
                    replace: float, stdev: float, limit: float) -> float:
    r = rng.random()
    if r < rate:
        x = x + float(rng.normal(0.0, power))
    elif r < rate + replace:
        x = float(rng.normal(0.0, stdev))
    return max(-limit, min(limit, x))


def mutate_genome(g: NEATGenome, rng: np.random.Generator, s: MutationSettings,
                  ids: NodeIds) -> NEATGenome:
    """neat-python's ``DefaultGenome.mutate``: structural mutations, each with its own
    probability, then every gene's attributes."""
    nodes = {n.id: n for n in g.nodes}
    conns = {c.key: c for c in g.connections}
    first_hidden = g.first_hidden
    if rng.random() < s.node_add_prob and conns:
        keys = list(conns)
        old = conns[keys[int(rng.integers(len(keys)))]]
        new_id = ids.for_split(old.key)
        if new_id not in nodes:
            nodes[new_id] = NodeGene(new_id, 0.0, s.activation_default)
            conns[old.key] = ConnectionGene(old.source, old.target, old.weight, False)
            conns[(old.source, new_id)] = ConnectionGene(old.source, new_id, 1.0)
            conns[(new_id, old.target)] = ConnectionGene(new_id, old.target, old.weight)
    if rng.random() < s.node_delete_prob:
        hidden = [i for i in nodes if i >= first_hidden]
        if hidden:
            victim = hidden[int(rng.integers(len(hidden)))]
            del nodes[victim]
            conns = {k: c for k, c in conns.items() if victim not in k}
    if rng.random() < s.conn_add_prob:
        sources = list(range(g.n_inputs)) + list(nodes)
        targets = list(nodes)
        src = sources[int(rng.integers(len(sources)))]
        dst = targets[int(rng.integers(len(targets)))]
        both_outputs = src >= g.n_inputs and src < first_hidden and dst < first_hidden
        if (src, dst) not in conns and not both_outputs:
            if not creates_cycle(list(conns.values()), src, dst):
                w = float(rng.normal(0.0, s.weight_init_stdev))
                conns[(src, dst)] = ConnectionGene(src, dst, max(-s.weight_limit,
                                                                 min(s.weight_limit, w)))
    if rng.random() < s.conn_delete_prob and conns:
        keys = list(conns)
        del conns[keys[int(rng.integers(len(keys)))]]
    new_conns = []
    for c in conns.values():
        w = _float_mutation(c.weight, rng, s.weight_mutate_rate, s.weight_mutate_power,
                            s.weight_replace_rate, s.weight_init_stdev, s.weight_limit)
        enabled = c.enabled
        if rng.random() < s.enabled_mutate_rate:
            enabled = bool(rng.random() < 0.5)
        new_conns.append(ConnectionGene(c.source, c.target, w, enabled))
    new_nodes = []
    for n in nodes.values():
        b = _float_mutation(n.bias, rng, s.bias_mutate_rate, s.bias_mutate_power,
                            s.bias_replace_rate, s.bias_init_stdev, s.bias_limit)
        act = n.activation
        if s.activation_options and rng.random() < s.activation_mutate_rate:
            act = s.activation_options[int(rng.integers(len(s.activation_options)))]
        new_nodes.append(NodeGene(n.id, b, act))
    outputs = [n for n in new_nodes if n.id < first_hidden]
    hidden_nodes = sorted((n for n in new_nodes if n.id >= first_hidden), key=lambda n: n.id)
    return NEATGenome(g.n_inputs, g.n_outputs, tuple(outputs + hidden_nodes), tuple(new_conns))


def crossover(fitter: NEATGenome, other: NEATGenome, rng: np.random.Generator) -> NEATGenome:
    """The child has the fitter parent's genes; a gene both parents have takes its attributes
    from either at random (neat-python's ``configure_crossover``). Its structure is the fitter
    parent's, so it is acyclic."""
    other_nodes = {n.id: n for n in other.nodes}
    other_conns = {c.key: c for c in other.connections}
    nodes = [n if n.id not in other_nodes or rng.random() < 0.5 else other_nodes[n.id]
             for n in fitter.nodes]
    conns = []
    for c in fitter.connections:
        o = other_conns.get(c.key)
        conns.append(c if o is None or rng.random() < 0.5 else o)
    return NEATGenome(fitter.n_inputs, fitter.n_outputs, tuple(nodes), tuple(conns))


def distance(a: NEATGenome, b: NEATGenome, c_disjoint: float, c_weight: float) -> float:
    """neat-python's genomic distance: nodes and connections, each
    ``(c_weight * attribute differences + c_disjoint * disjoint genes) / larger gene count``."""
    total = 0.0
    an = {n.id: n for n in a.nodes}
    bn = {n.id: n for n in b.nodes}
    diff = sum(abs(an[i].bias - bn[i].bias) + (an[i].activation != bn[i].activation)
               for i in an.keys() & bn.keys())
    disjoint = len(an.keys() ^ bn.keys())
    total += (c_weight * diff + c_disjoint * disjoint) / max(len(an), len(bn))
    ac = {c.key: c for c in a.connections}
    bc = {c.key: c for c in b.connections}
    if ac or bc:
        diff = sum(abs(ac[k].weight - bc[k].weight) + (ac[k].enabled != bc[k].enabled)
                   for k in ac.keys() & bc.keys())
        disjoint = len(ac.keys() ^ bc.keys())
        total += (c_weight * diff + c_disjoint * disjoint) / max(len(ac), len(bc))
    return total
