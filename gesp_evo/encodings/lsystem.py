"""The paper's L-System body encoding (docs/encodings.md), with its oscillators co-evolved.

Genome: 8 symbols (0-3 rectangles, 4-7 circles). Each symbol owns one module parameter set, one
oscillator and one rewriting rule of up to 3 children ``(site, child symbol)``. The axiom is one
node of symbol 0, so the root is always a rectangle.

Decoding follows the original exactly, because the tree's node order decides which nodes survive
the 41-node cut and which joint each oscillator drives:

- 7 passes; each walks the tree depth first and expands every node not yet expanded by appending
  copies of its rule's children, numbering new nodes with a running index. A visit does nothing
  once the running index exceeds 40 (checked on entry to every node, so the last expansion may
  overshoot 40; the flattening cuts it back).
- The tree is flattened depth first, pre-order, keeping the first 41 nodes.
- Every node of a symbol uses that symbol's module and oscillator (nodes of a symbol move in
  phase).

``decode`` returns the full tree; the world prunes nodes that would start below the ground at
build time, as the original did, so the pruned count is not the encoding's business.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from gesp_evo.encodings.base import (
    EncodingError,
    check_keys,
    clamp_module,
    mutate_module,
    mutate_oscillator,
    random_oscillator,
)
from gesp_evo.environments.modular2d.body import (
    NODE_LIMIT,
    SITES,
    BodySpec,
    ModuleParams,
    Node,
    Oscillator,
)

N_SYMBOLS = 8
#: Symbols 0-3 are rectangles, 4-7 circles.
SYMBOL_KINDS: tuple[str, ...] = ("rect",) * 4 + ("circle",) * 4
#: Most children a rule may hold (one per site).
MAX_CHILDREN = len(SITES)
PASSES = 7
#: Expansion stops once the running node index exceeds this (the original's ``max_size``).
MAX_INDEX = NODE_LIMIT - 1

Rule = tuple[tuple[str, int], ...]


def initial_module(symbol: int) -> ModuleParams:
    """The original's starting shape for a symbol: 0.2 x 0.8 boxes (below the 0.5 width limit)
    and r = 0.25 circles, both with angle pi/2."""
    if SYMBOL_KINDS[symbol] == "rect":
        return ModuleParams("rect", width=0.2, height=0.8, angle=math.pi / 2)
    return ModuleParams("circle", radius=0.25, angle=math.pi / 2)


def symbol_sites(symbol: int, original_quirks: bool = False) -> tuple[str, ...]:
    """Sites a rule of ``symbol`` may use.

    In the original, ``Circular2D`` never sets its ``connection_type``, so a circle offers no
    free site to ``Rule()`` and circles are always leaves (``randint(0, 0)`` children). The
    seed-2 reference population confirms this (30 of 30 tree sizes match only under it). The
    geometry for circle sites exists, so the intended behaviour gives circles all three sites;
    ``original_quirks`` restores the leaf-only circles.
    """
    if original_quirks and SYMBOL_KINDS[symbol] == "circle":
        return ()
    return SITES


def free_sites(rule: Rule, sites: Sequence[str] = SITES) -> list[str]:
    """Sites of a rule's module not used by its children, in enum order (left, right, top)."""
    used = {site for site, _ in rule}
    return [s for s in sites if s not in used]


@dataclass(frozen=True)
class LSystemGenome:
    """An L-System genome: per-symbol modules, oscillators and rules, plus mutation settings.

    Attributes:
        modules: 8 module parameter sets, symbols 0-3 rectangles, 4-7 circles.
        oscillators: 8 oscillators, one per symbol.
        rules: 8 rules; rule ``r`` lists the children ``(site, symbol)`` attached to every node of
            symbol ``r``, in the order they were added (this order sets node numbering).
        morph_rate: probability of each shape change and of each rule add/remove (MORPH, 0.01).
        ctrl_rate: probability of each oscillator parameter change (MUT, 0.01).
        sigma: mutation step (0.1; angles use ``sigma*pi``, frequency ``sigma/10``).
        original_quirks: reproduce the original's mutation bugs (docs/encodings.md): oscillator
            steps ``x += gauss(x, sigma)``, every module mutated twice per call, and rules that
            grow only while they have fewer than 2 children. Off by default: the intended
            operator is ``x + N(0, sigma)``, once per module, growth up to 3 children.
    """

    kind: ClassVar[str] = "lsystem"

    modules: tuple[ModuleParams, ...]
    oscillators: tuple[Oscillator, ...]
    rules: tuple[Rule, ...]
    morph_rate: float = 0.01
    ctrl_rate: float = 0.01
    sigma: float = 0.1
    original_quirks: bool = False
    _body: list[BodySpec] = field(default_factory=list, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "modules", tuple(self.modules))
        object.__setattr__(self, "oscillators", tuple(self.oscillators))
        object.__setattr__(
            self, "rules", tuple(tuple((str(s), int(c)) for s, c in r) for r in self.rules)
        )
        self._check()

    def _check(self) -> None:
        if len(self.modules) != N_SYMBOLS or len(self.oscillators) != N_SYMBOLS:
            raise EncodingError(f"an L-System genome needs {N_SYMBOLS} modules and oscillators")
        if len(self.rules) != N_SYMBOLS:
            raise EncodingError(f"an L-System genome needs {N_SYMBOLS} rules")
        for i, m in enumerate(self.modules):
            if m.kind != SYMBOL_KINDS[i]:
                raise EncodingError(f"modules[{i}] must be a {SYMBOL_KINDS[i]}, got {m.kind}")
            m.validate(f"modules[{i}]")
        for i, rule in enumerate(self.rules):
            allowed = symbol_sites(i, self.original_quirks)
            sites = [s for s, _ in rule]
            if len(set(sites)) != len(sites) or any(s not in allowed for s in sites):
                raise EncodingError(
                    f"rules[{i}]: sites must be distinct members of {allowed} "
                    f"(original_quirks={self.original_quirks})"
                )
            if any(not 0 <= c < N_SYMBOLS for _, c in rule):
                raise EncodingError(f"rules[{i}]: child symbols must lie in 0..{N_SYMBOLS - 1}")

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def random(
        cls, rng: np.random.Generator, *, original_quirks: bool = False, **settings: Any
    ) -> LSystemGenome:
        """A random genome as in the paper's initial population.

        Rules as the original's ``Rule()``: ``n = randint(0, 3)`` children, each on a free site
        chosen uniformly, with a uniform child symbol. Modules start at the original's fixed
        shapes. With ``original_quirks`` they stay exactly so (0.2-wide boxes below the width
        limit, offsets ``U(-pi, pi)`` outside their clamp); by default the shapes are clamped
        and offsets drawn inside ``[-alpha/2, alpha/2]``, i.e. what the first mutation would
        have produced, so that an unmutated genome already respects the limits.
        """
        modules = [initial_module(i) for i in range(N_SYMBOLS)]
        if not original_quirks:
            modules = [clamp_module(m) for m in modules]
        oscillators = [
            random_oscillator(rng, None if original_quirks else m.angle) for m in modules
        ]
        rules = [random_rule(rng, symbol_sites(i, original_quirks)) for i in range(N_SYMBOLS)]
        return cls(
            tuple(modules), tuple(oscillators), tuple(rules),
            original_quirks=original_quirks, **settings,
        )

    # -- variation ---------------------------------------------------------------------------
    def mutate(self, rng: np.random.Generator) -> LSystemGenome:
        """A mutated copy; ``self`` is unchanged.

        1. Each module: each shape parameter with probability ``morph_rate``, then its
           oscillator: each parameter with probability ``ctrl_rate``; clamps always apply (so
           the first mutation lifts the original's 0.2 widths to 0.5).
        2. Each rule: with probability ``morph_rate`` add a child on a random free site with a
           random symbol (while it has a free site; with quirks only while it has fewer than
           2 children, and never for circles); then with probability ``morph_rate`` remove a
           random child. With quirks the rule's module (and its oscillator) is mutated once
           more first, as the original did.
        """
        modules = list(self.modules)
        oscs = list(self.oscillators)
        quirks = self.original_quirks

        def mutate_symbol(i: int) -> None:
            modules[i] = mutate_module(modules[i], rng, self.morph_rate, self.sigma)
            oscs[i] = mutate_oscillator(
                oscs[i], rng, self.ctrl_rate, self.sigma, modules[i].angle,
                original_quirks=quirks,
            )

        for i in range(N_SYMBOLS):
            mutate_symbol(i)
        rules = []
        for i, rule in enumerate(self.rules):
            if quirks:
                mutate_symbol(i)
            children = list(rule)
            own_sites = symbol_sites(i, quirks)
            # The original grows a rule only while n < max_children - 1.
            grow_limit = len(own_sites) - 1 if quirks else len(own_sites)
            if rng.random() < self.morph_rate and len(children) < grow_limit:
                sites = free_sites(rule, own_sites)
                site = sites[int(rng.integers(len(sites)))]
                children.append((site, int(rng.integers(N_SYMBOLS))))
            if rng.random() < self.morph_rate and children:
                del children[int(rng.integers(len(children)))]
            rules.append(tuple(children))
        return LSystemGenome(
            tuple(modules), tuple(oscs), tuple(rules),
            self.morph_rate, self.ctrl_rate, self.sigma, quirks,
        )

    # -- decoding ----------------------------------------------------------------------------
    def expand(self) -> list[tuple[int, int, str | None]]:
        """The flattened tree as ``(symbol, parent position, site)`` in pre-order, at most 41.

        Exposed separately from ``decode`` because the reference tests compare tree sizes.
        """
        return expand_rules(self.rules)

    def decode(self) -> BodySpec:
        """The full (unpruned) body; nodes of symbol ``s`` use module ``s`` and oscillator ``s``."""
        if self._body:
            return self._body[0]
        nodes = tuple(
            Node(self.modules[sym], parent, site, sym) for sym, parent, site in self.expand()
        )
        body = BodySpec(nodes, self.oscillators)
        self._body.append(body)
        return body

    # -- (de)serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "modules": [m.to_dict() for m in self.modules],
            "oscillators": [o.to_dict() for o in self.oscillators],
            "rules": [[[s, c] for s, c in r] for r in self.rules],
            "morph_rate": self.morph_rate,
            "ctrl_rate": self.ctrl_rate,
            "sigma": self.sigma,
            "original_quirks": self.original_quirks,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LSystemGenome:
        check_keys(
            d,
            {"kind", "modules", "oscillators", "rules", "morph_rate", "ctrl_rate", "sigma",
             "original_quirks"},
            "lsystem genome",
        )
        if d.get("kind", cls.kind) != cls.kind:
            raise EncodingError(f"not an lsystem genome: kind={d.get('kind')!r}")
        try:
            return cls(
                tuple(ModuleParams.from_dict(m, f"modules[{i}]")
                      for i, m in enumerate(d["modules"])),
                tuple(Oscillator.from_dict(o, f"oscillators[{i}]")
                      for i, o in enumerate(d["oscillators"])),
                tuple(tuple((s, c) for s, c in r) for r in d["rules"]),
                float(d.get("morph_rate", 0.01)),
                float(d.get("ctrl_rate", 0.01)),
                float(d.get("sigma", 0.1)),
                bool(d.get("original_quirks", False)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, EncodingError):
                raise
            raise EncodingError(f"lsystem genome: {exc}") from None


def random_rule(rng: np.random.Generator, sites: Sequence[str] = SITES) -> Rule:
    """The original's ``Rule()`` with a numpy Generator: ``randint(0, len(sites))`` children on
    distinct free sites, each with a uniform child symbol."""
    sites = list(sites)
    n = int(rng.integers(0, len(sites) + 1))
    children = []
    for _ in range(n):
        site = sites.pop(int(rng.integers(len(sites))))
        children.append((site, int(rng.integers(N_SYMBOLS))))
    return tuple(children)


class _LNode:
    """A node of the growing L-System tree (mutable scratch space for ``expand_rules``)."""

    __slots__ = ("symbol", "site", "children", "expanded")

    def __init__(self, symbol: int, site: str | None) -> None:
        self.symbol = symbol
        self.site = site
        self.children: list[_LNode] = []
        self.expanded = False


def expand_rules(
    rules: Sequence[Rule], passes: int = PASSES, max_index: int = MAX_INDEX
) -> list[tuple[int, int, str | None]]:
    """Rewrite from the axiom (symbol 0) and flatten; see the module docstring for the order.

    Returns ``(symbol, parent position in the returned list, site)``, root first with parent -1.
    """
    root = _LNode(0, None)
    index = 0

    def visit(node: _LNode) -> None:
        nonlocal index
        if index > max_index:
            return
        if not node.expanded:
            node.expanded = True
            for site, symbol in rules[node.symbol]:
                index += 1
                node.children.append(_LNode(symbol, site))
        else:
            for child in node.children:
                visit(child)

    for _ in range(passes):
        visit(root)

    out: list[tuple[int, int, str | None]] = []
    limit = max_index + 1
    stack: list[tuple[_LNode, int]] = [(root, -1)]
    while stack and len(out) < limit:
        node, parent = stack.pop()
        pos = len(out)
        out.append((node.symbol, parent, node.site))
        stack.extend((c, pos) for c in reversed(node.children))
    return out
