"""Direct body encoding (docs/encodings.md, after the original's ``direct_encoding.py``).

The genome *is* the tree: every node holds its own module and its own oscillator, so unlike the
L-System no two nodes are forced to move in phase. Nodes are stored flat in depth-first
pre-order (the order ``BodySpec`` wants), each naming its parent's position and site; mutation
rebuilds the nesting, edits it and flattens it again, so ``decode`` is a plain copy.

Mutation walks the tree from the root, as the original ``mutateNode`` did. At each node:

1. each child is removed with probability ``morph_rate / 2 / n`` (``n`` = current node count;
   the root's children are never removed, as in the original, so a body cannot collapse to its
   root in one step), and the walk recurses into the kept children;
2. each free site gets a new random module with a new random oscillator with probability
   ``morph_rate / n``, while the body has fewer than 41 nodes and the node is shallower than the
   depth limit 7 (so both limits hold by construction). Unlike the original, every free site is
   tried (its loop skipped sites because it edited the list it iterated);
3. the node's own module and oscillator mutate as in the L-System (``x + N(0, sigma)``).

New modules are drawn uniformly inside the shape limits rather than copied from a fixed
template: the original's template (0.2 x 0.8 boxes, clamped to 0.5 wide) would make every new
node identical and leave all shape diversity to the slow per-parameter mutation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gesp_evo.encodings.base import (
    DEPTH_LIMIT,
    EncodingError,
    check_keys,
    clamp_module,
    mutate_module,
    mutate_oscillator,
    random_module,
    random_oscillator,
)
from gesp_evo.encodings.lsystem import initial_module
from gesp_evo.environments.modular2d.body import (
    NODE_LIMIT,
    SITES,
    BodySpec,
    ModuleParams,
    Node,
    Oscillator,
)

#: The original grows a fresh genome by calling mutate with these (high) rates five times.
GROWTH_CALLS = 5
GROWTH_RATE = 0.5


@dataclass(frozen=True)
class DirectNode:
    """One node of a direct genome: its shape, its own oscillator and where it hangs."""

    module: ModuleParams
    oscillator: Oscillator
    parent: int = -1
    site: str | None = None


class _TNode:
    """Mutable scratch tree used while mutating."""

    __slots__ = ("module", "oscillator", "site", "children")

    def __init__(self, module: ModuleParams, oscillator: Oscillator, site: str | None) -> None:
        self.module = module
        self.oscillator = oscillator
        self.site = site
        self.children: list[_TNode] = []


@dataclass(frozen=True)
class DirectGenome:
    """A body tree with per-node oscillators.

    Attributes:
        nodes: the tree in depth-first pre-order, root first (parent -1).
        morph_rate, ctrl_rate, sigma: mutation settings (the original's defaults).
    """

    kind: ClassVar[str] = "direct"

    nodes: tuple[DirectNode, ...]
    morph_rate: float = 0.01
    ctrl_rate: float = 0.01
    sigma: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", tuple(self.nodes))
        # BodySpec checks tree shape and the node limit; the depth limit is ours.
        body = self.decode()
        if body.depth() > DEPTH_LIMIT:
            raise EncodingError(f"direct genome deeper than {DEPTH_LIMIT}")

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def random(cls, rng: np.random.Generator, **settings: Any) -> DirectGenome:
        """A root box (the original's module 0, clamped) grown by five high-rate mutations."""
        root = DirectNode(
            clamp_module(initial_module(0)), random_oscillator(rng, initial_module(0).angle)
        )
        g = cls((root,), **settings)
        for _ in range(GROWTH_CALLS):
            g = g._mutated(rng, GROWTH_RATE, GROWTH_RATE, GROWTH_RATE)
        return cls(g.nodes, **settings)

    # -- variation ---------------------------------------------------------------------------
    def mutate(self, rng: np.random.Generator) -> DirectGenome:
        """A mutated copy (see the module docstring); ``self`` is unchanged."""
        return self._mutated(rng, self.morph_rate, self.ctrl_rate, self.sigma)

    def _mutated(
        self, rng: np.random.Generator, morph: float, ctrl: float, sigma: float
    ) -> DirectGenome:
        root = self._tree()
        count = [len(self.nodes)]

        def subtree_size(t: _TNode) -> int:
            return 1 + sum(subtree_size(c) for c in t.children)

        def walk(t: _TNode, depth: int) -> None:
            kept = []
            for child in t.children:
                if depth > 0 and rng.random() < morph / 2 / count[0]:
                    count[0] -= subtree_size(child)
                    continue
                kept.append(child)
            t.children = kept
            for child in kept:
                walk(child, depth + 1)
            used = {c.site for c in t.children}
            for site in SITES:
                if site in used:
                    continue
                if rng.random() < morph / count[0] and count[0] < NODE_LIMIT and (
                    depth < DEPTH_LIMIT
                ):
                    kind = "rect" if rng.random() < 0.5 else "circle"
                    module = random_module(kind, rng)
                    t.children.append(_TNode(module, random_oscillator(rng, module.angle), site))
                    count[0] += 1
            t.module = mutate_module(t.module, rng, morph, sigma)
            t.oscillator = mutate_oscillator(t.oscillator, rng, ctrl, sigma, t.module.angle)

        walk(root, 0)
        return DirectGenome(_flatten(root), self.morph_rate, self.ctrl_rate, self.sigma)

    def _tree(self) -> _TNode:
        tnodes = [_TNode(n.module, n.oscillator, n.site) for n in self.nodes]
        for i, n in enumerate(self.nodes[1:], start=1):
            tnodes[n.parent].children.append(tnodes[i])
        return tnodes[0]

    # -- decoding ----------------------------------------------------------------------------
    def decode(self) -> BodySpec:
        """Node ``i`` uses oscillator ``i``; the root's oscillator drives nothing."""
        return BodySpec(
            tuple(Node(n.module, n.parent, n.site, i) for i, n in enumerate(self.nodes)),
            tuple(n.oscillator for n in self.nodes),
        )

    # -- (de)serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "nodes": [
                {
                    "module": n.module.to_dict(),
                    "oscillator": n.oscillator.to_dict(),
                    "parent": n.parent,
                    "site": n.site,
                }
                for n in self.nodes
            ],
            "morph_rate": self.morph_rate,
            "ctrl_rate": self.ctrl_rate,
            "sigma": self.sigma,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DirectGenome:
        check_keys(d, {"kind", "nodes", "morph_rate", "ctrl_rate", "sigma"}, "direct genome")
        if d.get("kind", cls.kind) != cls.kind:
            raise EncodingError(f"not a direct genome: kind={d.get('kind')!r}")
        nodes = []
        for i, n in enumerate(d["nodes"]):
            check_keys(n, {"module", "oscillator", "parent", "site"}, f"nodes[{i}]")
            nodes.append(
                DirectNode(
                    ModuleParams.from_dict(n["module"], f"nodes[{i}].module"),
                    Oscillator.from_dict(n["oscillator"], f"nodes[{i}].oscillator"),
                    int(n.get("parent", -1)),
                    n.get("site"),
                )
            )
        return cls(
            tuple(nodes),
            float(d.get("morph_rate", 0.01)),
            float(d.get("ctrl_rate", 0.01)),
            float(d.get("sigma", 0.1)),
        )


def _flatten(root: _TNode) -> tuple[DirectNode, ...]:
    """Depth-first pre-order with parent positions."""
    out: list[DirectNode] = []
    stack: list[tuple[_TNode, int]] = [(root, -1)]
    while stack:
        t, parent = stack.pop()
        pos = len(out)
        out.append(DirectNode(t.module, t.oscillator, parent, t.site))
        stack.extend((c, pos) for c in reversed(t.children))
    return tuple(out)
