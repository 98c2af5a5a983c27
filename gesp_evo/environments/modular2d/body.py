"""``BodySpec``: a 2D modular creature as plain, JSON-safe data.

A body is a tree of modules (rectangles and circles) in depth-first pre-order, root first. Each
non-root node hangs from one attachment site (``left``, ``right``, ``top``) of its parent and is
driven by one open-loop sine oscillator. Oscillators live in a separate list so that nodes built
from the same L-System symbol can share one (and move in phase, as in the original), while a
direct encoding gives every node its own.

Encodings decode genomes into this; the simulator builds pymunk bodies from it. Nothing here
touches pymunk.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from gesp_evo.errors import BodySpecError

ModuleKind = Literal["rect", "circle"]
SITES: tuple[str, ...] = ("left", "right", "top")
#: Most nodes a body may have: the L-System's 41 (max_size 40 plus the root).
NODE_LIMIT = 41


def _num(value: Any, where: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise BodySpecError(f"{where} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise BodySpecError(f"{where} must be finite, got {value!r}")
    if positive and value <= 0:
        raise BodySpecError(f"{where} must be positive, got {value!r}")
    return value


@dataclass(frozen=True)
class ModuleParams:
    """Shape of one module. ``angle`` is the module's angle parameter alpha (docs/modular2d.md): it sets
    where the left/right sites sit and the range of its oscillator's offset."""

    kind: ModuleKind = "rect"
    width: float = 0.2
    height: float = 0.8
    radius: float = 0.25
    angle: float = math.pi / 2

    def validate(self, where: str = "module") -> None:
        if self.kind not in ("rect", "circle"):
            raise BodySpecError(f"{where}.kind must be 'rect' or 'circle', got {self.kind!r}")
        if self.kind == "rect":
            _num(self.width, f"{where}.width", positive=True)
            _num(self.height, f"{where}.height", positive=True)
        else:
            _num(self.radius, f"{where}.radius", positive=True)
        _num(self.angle, f"{where}.angle")

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "rect":
            return {"kind": "rect", "width": self.width, "height": self.height, "angle": self.angle}
        return {"kind": "circle", "radius": self.radius, "angle": self.angle}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "module") -> ModuleParams:
        if not isinstance(d, Mapping):
            raise BodySpecError(f"{where} must be a mapping, got {type(d).__name__}")
        kind = d.get("kind", "rect")
        allowed = {"kind", "angle"} | ({"width", "height"} if kind == "rect" else {"radius"})
        unknown = set(d) - allowed
        if kind not in ("rect", "circle"):
            raise BodySpecError(f"{where}.kind must be 'rect' or 'circle', got {kind!r}")
        if unknown:
            raise BodySpecError(f"{where}: unknown field(s) {sorted(unknown)} for a {kind}")
        fields: dict[str, Any] = {k: (v if k == "kind" else _num(v, f"{where}.{k}"))
                                  for k, v in d.items()}
        m = cls(**fields)
        m.validate(where)
        return m


@dataclass(frozen=True)
class Oscillator:
    """Open-loop sine controller (docs/modular2d.md): each frame ``phase_state += frequency`` and the
    joint target is ``amplitude * sin(phase_state + phase) + offset``."""

    amplitude: float = 0.0
    phase: float = 0.0
    frequency: float = 0.0
    offset: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return {
            "amplitude": self.amplitude,
            "phase": self.phase,
            "frequency": self.frequency,
            "offset": self.offset,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "oscillator") -> Oscillator:
        if not isinstance(d, Mapping):
            raise BodySpecError(f"{where} must be a mapping, got {type(d).__name__}")
        unknown = set(d) - {"amplitude", "phase", "frequency", "offset"}
        if unknown:
            raise BodySpecError(f"{where}: unknown field(s) {sorted(unknown)}")
        return cls(**{k: _num(v, f"{where}.{k}") for k, v in d.items()})


@dataclass(frozen=True)
class Node:
    """One module of the tree: its shape, where it hangs (``parent`` index and the parent's
    ``site``; -1 and None for the root) and which oscillator drives its joint."""

    module: ModuleParams
    parent: int = -1
    site: str | None = None
    oscillator: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "module": self.module.to_dict(),
            "parent": self.parent,
            "site": self.site,
            "oscillator": self.oscillator,
        }


@dataclass(frozen=True)
class BodySpec:
    """A whole creature: nodes in depth-first pre-order (root first) plus their oscillators."""

    nodes: tuple[Node, ...]
    oscillators: tuple[Oscillator, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", tuple(self.nodes))
        object.__setattr__(self, "oscillators", tuple(self.oscillators))
        self.validate()

    # -- checks ------------------------------------------------------------------------------
    def validate(self, node_limit: int = NODE_LIMIT) -> None:
        """Raise BodySpecError unless this is a well-formed tree within the node limit."""
        n = len(self.nodes)
        if n == 0:
            raise BodySpecError("a body needs at least one node (the root)")
        if n > node_limit:
            raise BodySpecError(f"body has {n} nodes, more than the limit of {node_limit}")
        used: set[tuple[int, str]] = set()
        for i, node in enumerate(self.nodes):
            where = f"nodes[{i}]"
            if not isinstance(node, Node):
                raise BodySpecError(f"{where} is not a Node")
            node.module.validate(f"{where}.module")
            if isinstance(node.oscillator, bool) or not isinstance(node.oscillator, int):
                raise BodySpecError(f"{where}.oscillator must be an integer index")
            if self.oscillators and not (0 <= node.oscillator < len(self.oscillators)):
                raise BodySpecError(
                    f"{where}.oscillator={node.oscillator} is out of range "
                    f"(the body has {len(self.oscillators)} oscillators)"
                )
            if i == 0:
                if node.parent != -1:
                    raise BodySpecError(f"{where} is the root and must have parent -1")
                continue
            if isinstance(node.parent, bool) or not isinstance(node.parent, int):
                raise BodySpecError(f"{where}.parent must be an integer index")
            if not (0 <= node.parent < i):
                raise BodySpecError(
                    f"{where}.parent={node.parent}: a parent must come before its child in "
                    "depth-first order (this rules out cycles and second roots)"
                )
            if node.site not in SITES:
                raise BodySpecError(f"{where}.site must be one of {SITES}, got {node.site!r}")
            key = (node.parent, node.site)
            if key in used:
                raise BodySpecError(
                    f"{where}: site {node.site!r} of node {node.parent} is already taken"
                )
            used.add(key)

    # -- derived facts -------------------------------------------------------------------------
    def depth(self) -> int:
        """Depth of the tree (the root is at depth 0)."""
        depths = [0] * len(self.nodes)
        for i, node in enumerate(self.nodes[1:], start=1):
            depths[i] = depths[node.parent] + 1
        return max(depths)

    # -- (de)serialisation ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "nodes": [n.to_dict() for n in self.nodes],
            "oscillators": [o.to_dict() for o in self.oscillators],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BodySpec:
        if not isinstance(d, Mapping):
            raise BodySpecError(f"a body spec must be a mapping, got {type(d).__name__}")
        unknown = set(d) - {"nodes", "oscillators"}
        if unknown:
            raise BodySpecError(f"body spec: unknown field(s) {sorted(unknown)}")
        raw_nodes = d.get("nodes")
        if not isinstance(raw_nodes, list):
            raise BodySpecError("body spec: 'nodes' must be a list")
        if len(raw_nodes) > NODE_LIMIT:
            raise BodySpecError(
                f"body has {len(raw_nodes)} nodes, more than the limit of {NODE_LIMIT}"
            )
        nodes = []
        for i, rn in enumerate(raw_nodes):
            where = f"nodes[{i}]"
            if not isinstance(rn, Mapping):
                raise BodySpecError(f"{where} must be a mapping")
            unknown = set(rn) - {"module", "parent", "site", "oscillator"}
            if unknown:
                raise BodySpecError(f"{where}: unknown field(s) {sorted(unknown)}")
            nodes.append(
                Node(
                    module=ModuleParams.from_dict(rn.get("module", {}), f"{where}.module"),
                    parent=rn.get("parent", -1),
                    site=rn.get("site"),
                    oscillator=rn.get("oscillator", 0),
                )
            )
        oscillators = [
            Oscillator.from_dict(o, f"oscillators[{i}]")
            for i, o in enumerate(d.get("oscillators", []) or [])
        ]
        return cls(tuple(nodes), tuple(oscillators))

    @classmethod
    def from_json(cls, text: str) -> BodySpec:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise BodySpecError(f"body spec is not valid JSON: {exc}") from None
        return cls.from_dict(data)

    @classmethod
    def load(cls, path: str | Path) -> BodySpec:
        p = Path(path)
        if not p.is_file():
            raise BodySpecError(f"body spec file not found: {p}")
        try:
            return cls.from_json(p.read_text())
        except UnicodeDecodeError:
            raise BodySpecError(f"{p}: not UTF-8 text") from None
        except BodySpecError as exc:
            raise BodySpecError(f"{p}: {exc}") from None


def single_module_body(module: ModuleParams | None = None) -> BodySpec:
    """A body of one module (the root) with an idle oscillator."""
    return BodySpec((Node(module or ModuleParams()),), (Oscillator(),))


def default_body() -> BodySpec:
    """A small three-module creature (a torso with two legs in anti-phase), used when no body
    is given so that ``gym.make("gesp_evo/Modular2D-v0")`` works out of the box."""
    torso = ModuleParams("rect", width=0.5, height=0.5, angle=math.pi / 2)
    leg = ModuleParams("rect", width=0.2, height=0.8, angle=math.pi / 2)
    return BodySpec(
        (
            Node(torso),
            Node(leg, parent=0, site="left", oscillator=1),
            Node(leg, parent=0, site="right", oscillator=2),
        ),
        (
            Oscillator(),
            Oscillator(amplitude=0.8, phase=0.0, frequency=0.1, offset=0.0),
            Oscillator(amplitude=0.8, phase=math.pi, frequency=0.1, offset=0.0),
        ),
    )


def coerce_body(body: BodySpec | dict | str | Path | None) -> BodySpec:
    """A BodySpec from a spec, a mapping, a JSON string or a JSON file path (None: default)."""
    if body is None:
        return default_body()
    if isinstance(body, BodySpec):
        return body
    if isinstance(body, dict):
        return BodySpec.from_dict(body)
    if isinstance(body, str) and body.lstrip().startswith("{"):
        return BodySpec.from_json(body)
    if isinstance(body, str | Path):
        return BodySpec.load(body)
    raise BodySpecError(
        f"body must be a BodySpec, a mapping, JSON or a path, got {type(body).__name__}"
    )
