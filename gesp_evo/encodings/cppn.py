"""CPPN body encoding (docs/encodings.md), with a small NEAT-style network of our own.

Why not neat-python: we need only a feed-forward network, three structural mutations and exact,
JSON-safe round trips driven by a numpy ``Generator``. neat-python draws from the global
``random`` module (the project never uses global random state), ties its genomes to a config file and a
global innovation tracker, and pickles; wrapping it would cost more than these ~200 lines.
Without crossover (the learners here use none) NEAT's innovation numbers and speciation are not
needed, so connections are keyed by their ``(source, target)`` pair.

Network: input nodes 0..2 plus a bias node 3, output nodes 4..13, hidden nodes from 14 up. Each
hidden or output node computes ``act(bias + sum(w * x))`` with ``act`` in {sin, tanh, gauss};
outputs start as ``sin`` (the original's default activation). Cycles are never created, so the
network is evaluated once in topological order.

Decoding (as in the original ``network_encoding.py``, with its bugs fixed where they made outputs
meaningless): grow breadth first from a root rectangle. For every node shallower than the depth
limit and every site of it, in site order, query the network with
``[1 - 2*depth/7, 1 - 2*(symbol+1)/8, site value]`` (site value: the site's sign in the parent,
docs/modular2d.md). Output 0 > 0.5 creates a child, while the body has fewer than 41 nodes; output 1 picks
its symbol ``int((o1/2 + 0.5) * 7)`` (0-3 rectangles, 4-7 circles); outputs 2-4 set its shape
(width, height, angle; circles use 2 and 4) by mapping ``[-1, 1]`` onto the limits (the
original fed output 2 to both width and height and mapped it outside the limits); outputs 5-8 set
its oscillator (amplitude, phase, offset, frequency) as the original ``setControl``. The root
takes its shape and oscillator from a query at depth 0 with site value 0. The returned nodes are
reordered depth first, pre-order.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from gesp_evo.encodings.base import (
    CIRCLE_ANGLE,
    CIRCLE_RADIUS,
    DEPTH_LIMIT,
    FREQUENCY,
    RECT_ANGLE,
    RECT_SIZE,
    EncodingError,
    check_keys,
    clamp,
    clamp_oscillator,
)
from gesp_evo.encodings.pruning import SITE_SIGN
from gesp_evo.environments.modular2d.body import (
    NODE_LIMIT,
    SITES,
    BodySpec,
    ModuleParams,
    Node,
    Oscillator,
)

N_INPUTS = 3
BIAS = N_INPUTS  # node id of the constant-1 input
N_OUTPUTS = 10
FIRST_OUTPUT = N_INPUTS + 1
FIRST_HIDDEN = FIRST_OUTPUT + N_OUTPUTS
ACTIVATIONS: tuple[str, ...] = ("sin", "tanh", "gauss")


def _gauss(x: float) -> float:
    return math.exp(-x * x)


#: each activation's function, by its name in the genome
_FUNCTIONS: dict[str, Callable[[float], float]] = {"sin": math.sin, "tanh": math.tanh,
                                                   "gauss": _gauss}

#: one step of the network's evaluation: node id, bias, activation, (weight, source) inputs
_Step = tuple[int, float, Callable[[float], float], tuple[tuple[float, int], ...]]


@dataclass(frozen=True)
class CPPNNode:
    """A hidden or output neuron."""

    id: int
    activation: str = "sin"
    bias: float = 0.0


@dataclass(frozen=True)
class CPPNConnection:
    """A weighted edge ``source -> target``; disabled edges are kept (NEAT-style) but ignored."""

    source: int
    target: int
    weight: float
    enabled: bool = True


@dataclass(frozen=True)
class CPPNGenome:
    """A feed-forward CPPN and its mutation settings.

    Mutation (one call): every weight and bias is perturbed by ``N(0, weight_sigma)`` with
    probability ``weight_rate`` (or redrawn from ``N(0, 1)`` with probability
    ``weight_replace_rate``); then, with their own probabilities, one connection is split by a
    new node (``add_node_rate``), one new acyclic connection is added (``add_conn_rate``), one
    hidden node changes activation (``activation_rate``) and one connection toggles
    (``toggle_rate``).
    """

    kind: ClassVar[str] = "cppn"

    nodes: tuple[CPPNNode, ...]
    connections: tuple[CPPNConnection, ...]
    weight_rate: float = 0.8
    weight_sigma: float = 0.5
    weight_replace_rate: float = 0.1
    add_node_rate: float = 0.2
    add_conn_rate: float = 0.3
    activation_rate: float = 0.1
    toggle_rate: float = 0.05
    _order: list[list[int]] = field(default_factory=list, init=False, compare=False, repr=False)
    _plan: list[tuple[list[_Step], int]] = field(default_factory=list, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", tuple(self.nodes))
        object.__setattr__(self, "connections", tuple(self.connections))
        ids = [n.id for n in self.nodes]
        if len(ids) < N_OUTPUTS:
            raise EncodingError(f"cppn: needs at least the {N_OUTPUTS} output nodes")
        if len(set(ids)) != len(ids):
            raise EncodingError("cppn: duplicate node ids")
        if any(not FIRST_OUTPUT <= i < FIRST_OUTPUT + N_OUTPUTS for i in ids[:N_OUTPUTS]) or any(
            i < FIRST_HIDDEN for i in ids[N_OUTPUTS:]
        ):
            raise EncodingError("cppn: the first 10 nodes must be the outputs, then hidden nodes")
        for n in self.nodes:
            if n.activation not in ACTIVATIONS:
                raise EncodingError(f"cppn: unknown activation {n.activation!r}")
        known = set(ids) | set(range(N_INPUTS + 1))
        pairs = set()
        for c in self.connections:
            if c.source not in known or c.target not in set(ids):
                raise EncodingError(f"cppn: connection {c.source}->{c.target} names no node")
            if (c.source, c.target) in pairs:
                raise EncodingError(f"cppn: duplicate connection {c.source}->{c.target}")
            pairs.add((c.source, c.target))
        self._topological_order()  # raises on cycles

    # -- network -----------------------------------------------------------------------------
    def _topological_order(self) -> list[int]:
        if self._order:
            return self._order[0]
        incoming: dict[int, list[int]] = {n.id: [] for n in self.nodes}
        for c in self.connections:
            incoming[c.target].append(c.source)
        done = set(range(N_INPUTS + 1))
        order: list[int] = []
        pending = [n.id for n in self.nodes]
        while pending:
            ready = [i for i in pending if all(s in done for s in incoming[i])]
            if not ready:
                raise EncodingError("cppn: the connections contain a cycle")
            for i in ready:
                done.add(i)
                order.append(i)
            pending = [i for i in pending if i not in done]
        self._order.append(order)
        return order

    def _evaluation_plan(self) -> tuple[list[_Step], int]:
        """The network as the steps ``activate`` runs, and how many value slots they use: per
        node in topological order, its slot, bias, activation function and enabled incoming
        (weight, source slot) pairs. Slots: the inputs, the bias and the outputs keep their
        ids, hidden nodes follow in node order. Built once per
        genome: a body's decode queries the network once per module slot (dozens of times),
        and building the lookups per query was most of the decode's cost."""
        if self._plan:
            return self._plan[0]
        slot = {i: i for i in range(FIRST_HIDDEN)}  # inputs, bias, outputs by id
        for n in self.nodes:
            if n.id >= FIRST_HIDDEN:
                slot[n.id] = len(slot)
        by_id = {n.id: n for n in self.nodes}
        incoming: dict[int, list[tuple[float, int]]] = {n.id: [] for n in self.nodes}
        for c in self.connections:
            if c.enabled:
                incoming[c.target].append((c.weight, slot[c.source]))
        steps = [(slot[i], by_id[i].bias, _FUNCTIONS[by_id[i].activation], tuple(incoming[i]))
                 for i in self._topological_order()]
        plan = (steps, len(slot))
        self._plan.append(plan)
        return plan

    def activate(self, inputs: tuple[float, float, float]) -> list[float]:
        """The 10 outputs for one query (deterministic).

        Each node's input is summed left to right in connection order, from 0.0 (the sum
        Python 3.11's ``sum`` gives; 3.12's compensates, so a written-out fold keeps every
        Python version on the same bits). Values live in a list indexed by slot (see
        ``_evaluation_plan``): a decode asks this dozens of times per body."""
        plan, n_slots = self._evaluation_plan()
        values = [0.0] * n_slots
        values[0], values[1], values[2] = float(inputs[0]), float(inputs[1]), float(inputs[2])
        values[BIAS] = 1.0
        for slot, bias, function, incoming in plan:
            total = 0.0
            for w, src in incoming:
                total += w * values[src]
            values[slot] = function(bias + total)
        return values[FIRST_OUTPUT:FIRST_OUTPUT + N_OUTPUTS]

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def random(cls, rng: np.random.Generator, **settings: Any) -> CPPNGenome:
        """Inputs and bias fully connected to the outputs with ``N(0, 1)`` weights."""
        nodes = tuple(CPPNNode(FIRST_OUTPUT + k, "sin", 0.0) for k in range(N_OUTPUTS))
        conns = tuple(
            CPPNConnection(s, FIRST_OUTPUT + k, float(rng.normal()))
            for k in range(N_OUTPUTS)
            for s in range(N_INPUTS + 1)
        )
        return cls(nodes, conns, **settings)

    def _settings(self) -> dict[str, float]:
        return {
            "weight_rate": self.weight_rate,
            "weight_sigma": self.weight_sigma,
            "weight_replace_rate": self.weight_replace_rate,
            "add_node_rate": self.add_node_rate,
            "add_conn_rate": self.add_conn_rate,
            "activation_rate": self.activation_rate,
            "toggle_rate": self.toggle_rate,
        }

    def _perturb(self, x: float, rng: np.random.Generator) -> float:
        u = rng.random()
        if u < self.weight_replace_rate:
            return float(rng.normal())
        if u < self.weight_replace_rate + self.weight_rate:
            return x + float(rng.normal(0.0, self.weight_sigma))
        return x

    # -- variation ---------------------------------------------------------------------------
    def mutate(self, rng: np.random.Generator) -> CPPNGenome:
        """A mutated copy (see the class docstring); ``self`` is unchanged."""
        nodes = [CPPNNode(n.id, n.activation, self._perturb(n.bias, rng)) for n in self.nodes]
        conns = [
            CPPNConnection(c.source, c.target, self._perturb(c.weight, rng), c.enabled)
            for c in self.connections
        ]
        if rng.random() < self.add_node_rate:
            enabled = [i for i, c in enumerate(conns) if c.enabled]
            if enabled:
                k = enabled[int(rng.integers(len(enabled)))]
                old = conns[k]
                new_id = max(n.id for n in nodes) + 1
                act = ACTIVATIONS[int(rng.integers(len(ACTIVATIONS)))]
                nodes.append(CPPNNode(new_id, act, 0.0))
                conns[k] = CPPNConnection(old.source, old.target, old.weight, False)
                conns.append(CPPNConnection(old.source, new_id, 1.0))
                conns.append(CPPNConnection(new_id, old.target, old.weight))
        if rng.random() < self.add_conn_rate:
            candidate = _new_connection(nodes, conns, rng)
            if candidate is not None:
                conns.append(CPPNConnection(candidate[0], candidate[1], float(rng.normal())))
        if rng.random() < self.activation_rate:
            hidden = [i for i, n in enumerate(nodes) if n.id >= FIRST_HIDDEN]
            if hidden:
                k = hidden[int(rng.integers(len(hidden)))]
                act = ACTIVATIONS[int(rng.integers(len(ACTIVATIONS)))]
                nodes[k] = CPPNNode(nodes[k].id, act, nodes[k].bias)
        if rng.random() < self.toggle_rate and conns:
            k = int(rng.integers(len(conns)))
            c = conns[k]
            conns[k] = CPPNConnection(c.source, c.target, c.weight, not c.enabled)
        return CPPNGenome(tuple(nodes), tuple(conns), **self._settings())

    # -- decoding ----------------------------------------------------------------------------
    def decode(self) -> BodySpec:
        """Grow the body breadth first (module docstring); at most 41 nodes, depth at most 7."""
        root_out = self.activate((1.0, 1.0 - 2.0 / 8, 0.0))
        root_module = _shape("rect", root_out)
        grown: list[tuple[int, int, str | None, ModuleParams, Oscillator, int]] = [
            (0, -1, None, root_module, _oscillator(root_out, root_module.angle), 0)
        ]  # (symbol, parent index in ``grown``, site, module, oscillator, depth)
        head = 0
        while head < len(grown) and len(grown) < NODE_LIMIT:
            symbol, _, _, module, _, depth = grown[head]
            if depth < DEPTH_LIMIT:
                for site in SITES:
                    if len(grown) >= NODE_LIMIT:
                        break
                    out = self.activate(
                        (1.0 - 2.0 * depth / DEPTH_LIMIT, 1.0 - 2.0 * (symbol + 1) / 8,
                         SITE_SIGN[module.kind][site])
                    )
                    if out[0] > 0.5:
                        child_symbol = min(7, max(0, int((out[1] / 2 + 0.5) * 7)))
                        kind = "rect" if child_symbol < 4 else "circle"
                        child = _shape(kind, out)
                        grown.append(
                            (child_symbol, head, site, child, _oscillator(out, child.angle),
                             depth + 1)
                        )
            head += 1
        return _preorder_body(grown)

    # -- (de)serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "nodes": [[n.id, n.activation, n.bias] for n in self.nodes],
            "connections": [[c.source, c.target, c.weight, c.enabled] for c in self.connections],
            **self._settings(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CPPNGenome:
        keys = {"kind", "nodes", "connections"} | set(cls.__dataclass_fields__) - {"_order"}
        check_keys(d, keys, "cppn genome")
        if d.get("kind", cls.kind) != cls.kind:
            raise EncodingError(f"not a cppn genome: kind={d.get('kind')!r}")
        try:
            nodes = tuple(CPPNNode(int(i), str(a), float(b)) for i, a, b in d["nodes"])
            conns = tuple(
                CPPNConnection(int(s), int(t), float(w), bool(e)) for s, t, w, e in d["connections"]
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise EncodingError(f"cppn genome: {exc}") from None
        settings = {k: float(d[k]) for k in d if k not in {"kind", "nodes", "connections"}}
        return cls(nodes, conns, **settings)


def _new_connection(
    nodes: list[CPPNNode], conns: list[CPPNConnection], rng: np.random.Generator
) -> tuple[int, int] | None:
    """A random ``(source, target)`` not yet connected whose addition keeps the graph acyclic."""
    existing = {(c.source, c.target) for c in conns}
    outputs = {FIRST_OUTPUT + k for k in range(N_OUTPUTS)}
    sources = list(range(N_INPUTS + 1)) + [n.id for n in nodes if n.id not in outputs]
    targets = [n.id for n in nodes]
    succ: dict[int, list[int]] = {}
    for c in conns:
        succ.setdefault(c.source, []).append(c.target)

    def reachable(a: int) -> set[int]:
        """Every node a path from ``a`` reaches, ``a`` included."""
        stack, seen = [a], set()
        while stack:
            x = stack.pop()
            if x in seen:
                continue
            seen.add(x)
            stack.extend(succ.get(x, []))
        return seen

    # s -> t closes a cycle when t already reaches s; one sweep per target, not per pair
    below = {t: reachable(t) for t in targets}
    pairs = [
        (s, t) for s in sources for t in targets
        if s != t and (s, t) not in existing and s not in below[t]
    ]
    if not pairs:
        return None
    return pairs[int(rng.integers(len(pairs)))]


def _lerp(x: float, bounds: tuple[float, float]) -> float:
    """Map ``x`` in [-1, 1] onto ``bounds`` (clamped, so tanh/gauss/sin outputs all fit)."""
    lo, hi = bounds
    return clamp(lo + (x + 1.0) * 0.5 * (hi - lo), bounds)


def _shape(kind: str, out: list[float]) -> ModuleParams:
    if kind == "rect":
        return ModuleParams(
            "rect",
            width=_lerp(out[2], RECT_SIZE),
            height=_lerp(out[3], RECT_SIZE),
            angle=_lerp(out[4], RECT_ANGLE),
        )
    return ModuleParams(
        "circle", radius=_lerp(out[2], CIRCLE_RADIUS), angle=_lerp(out[4], CIRCLE_ANGLE)
    )


def _oscillator(out: list[float], module_angle: float) -> Oscillator:
    """The original ``setControl(a, b, c, d)``: amplitude, phase, offset, frequency, clamped."""
    return clamp_oscillator(
        Oscillator(
            amplitude=(out[5] + 1.0) * 0.5,
            phase=out[6],
            frequency=out[8] * FREQUENCY[1],
            offset=out[7] * math.pi,
        ),
        module_angle,
    )


def _preorder_body(
    grown: list[tuple[int, int, str | None, ModuleParams, Oscillator, int]],
) -> BodySpec:
    children: list[list[int]] = [[] for _ in grown]
    for i, g in enumerate(grown[1:], start=1):
        children[g[1]].append(i)
    order: list[int] = []
    stack = [0]
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(children[i]))
    position = {old: new for new, old in enumerate(order)}
    nodes = []
    for new, old in enumerate(order):
        _, parent, site, module, _, _ = grown[old]
        nodes.append(Node(module, position[parent] if parent >= 0 else -1, site, new))
    return BodySpec(tuple(nodes), tuple(grown[old][4] for old in order))
