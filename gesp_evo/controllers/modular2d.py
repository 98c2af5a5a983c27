"""The 2D creature's controller as a vector, apart from its body.

In the co-evolved encodings a genome carries body and oscillator genes together. The nested loop
learns the controller of a fixed body instead, so it needs the body alone and a controller vector
sized by it. Each joint (every node but the root) gets its own oscillator with four parameters,
in the order amplitude, phase, frequency, offset, within the limits the 2D encodings use
(``gesp_evo.encodings.base``): amplitude [0, 1], phase [-1, 1], frequency [-0.1, 0.1] and offset
[-a/2, a/2] where ``a`` is the angle parameter of the joint's own (child) module.

Learners search the normalised box ``[-1, 1]^n``: coordinate ``x`` maps to
``centre + half_width * clip(x, -1, 1)``. So a search that starts at 0 starts at the middle of
every range, one step size suits every parameter, and no decoded controller leaves its limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gesp_evo.encodings.base import AMPLITUDE, FREQUENCY, PHASE
from gesp_evo.environments.modular2d.body import BodySpec, Node, Oscillator

#: Parameters per joint, in vector order.
JOINT_PARAMETERS: tuple[str, ...] = ("amplitude", "phase", "frequency", "offset")


@dataclass(frozen=True)
class ControllerSpace:
    """Where each coordinate of a body's controller vector lives.

    Attributes:
        low, high: bounds of every decoded parameter (``4 * joints`` entries).
        joint_paths: each joint's path from the root (the attachment sites walked), the key
            by which a child body inherits a parent's controller.
    """

    low: np.ndarray
    high: np.ndarray
    joint_paths: tuple[tuple[str, ...], ...]

    @property
    def size(self) -> int:
        return int(self.low.size)

    @property
    def joints(self) -> int:
        return len(self.joint_paths)

    def decode(self, x: np.ndarray) -> np.ndarray:
        """Normalised ``x`` in ``[-1, 1]^n`` (clipped) to parameter values within the bounds."""
        x = np.clip(np.asarray(x, dtype=float), -1.0, 1.0)
        if x.shape != self.low.shape:
            raise ValueError(f"controller vector has {x.size} entries, this body needs {self.size}")
        return (self.low + self.high) / 2 + (self.high - self.low) / 2 * x


def node_paths(body: BodySpec) -> list[tuple[str, ...]]:
    """The site path from the root of every node (the root's is empty)."""
    paths: list[tuple[str, ...]] = [()]
    for node in body.nodes[1:]:
        paths.append(paths[node.parent] + (str(node.site),))
    return paths


def controller_space(body: BodySpec) -> ControllerSpace:
    """The controller space of ``body``: four bounded parameters per joint."""
    low, high = [], []
    for node in body.nodes[1:]:
        half = node.module.angle / 2
        for lo, hi in (AMPLITUDE, PHASE, FREQUENCY, (-half, half)):
            low.append(lo)
            high.append(hi)
    return ControllerSpace(np.array(low, dtype=float), np.array(high, dtype=float),
                           tuple(node_paths(body)[1:]))


def body_without_controller(body: BodySpec) -> BodySpec:
    """``body`` with every node driven by its own idle oscillator (the shape alone)."""
    nodes = tuple(Node(n.module, n.parent, n.site, i) for i, n in enumerate(body.nodes))
    return BodySpec(nodes, tuple(Oscillator() for _ in nodes))


def apply_controller(body: BodySpec, x: np.ndarray, space: ControllerSpace | None = None) -> BodySpec:
    """``body`` driven by the controller ``x`` (normalised): one oscillator per node, the
    root's idle (it has no joint)."""
    space = space or controller_space(body)
    values = space.decode(x).reshape(-1, 4) if space.size else np.zeros((0, 4))
    oscillators = [Oscillator()] + [Oscillator(*map(float, row)) for row in values]
    nodes = tuple(Node(n.module, n.parent, n.site, i) for i, n in enumerate(body.nodes))
    return BodySpec(nodes, tuple(oscillators))


def inherit_controller(parent_space: ControllerSpace, parent_x: np.ndarray,
                       child_space: ControllerSpace) -> np.ndarray:
    """A start for the child's controller from the parent's best: each child joint whose path
    from the root exists in the parent takes that joint's four (normalised) values; the other
    joints start at 0, the middle of their ranges."""
    by_path = {p: i for i, p in enumerate(parent_space.joint_paths)}
    px = np.asarray(parent_x, dtype=float).reshape(-1, 4) if parent_space.size else np.zeros((0, 4))
    out = np.zeros((child_space.joints, 4))
    for j, path in enumerate(child_space.joint_paths):
        i = by_path.get(path)
        if i is not None:
            out[j] = px[i]
    return out.ravel()
