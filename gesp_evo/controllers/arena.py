"""A wheeled body's controller as a vector: an Elman network sized by the body.

The network is the arena's (``gesp_evo.controllers.elman``): one input per distance sensor plus
the constant bias input, 8 hidden units with 8 context units, one output per driven wheel. So a
body with ``s`` sensors and ``w`` wheels has ``elman_n_params(s, 8, w)`` parameters (171 for the
default 2-sensor, 4-wheel robot) and the inner learner searches exactly that many.

Normalisation. NIPES and CMA-ES search ``R^n`` around a mean drawn from ``U[-1, 1]^n`` with a
step size of 1, which is the weight scale the arena's NIPES runs used (initial weights within
[-1, 1], samples used unclipped). So the normalised unit *is* the weight unit: a vector is used
as the network's weights as it is, neither scaled nor clipped. The (mu + lambda) alternative
searches the box ``[-1, 1]^n`` (``VectorGenome``), which under the same map is the initial
weight range. Keeping the map the identity means a controller learned in a nested run is the
same vector a flat arena run would store, and an inherited start means the same weights in the
child as in the parent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gesp_evo.controllers.elman import elman_n_params
from gesp_evo.environments.arena.robot import RobotSpec

#: hidden (and context) units of every body's network
HIDDEN = 8


@dataclass(frozen=True)
class ArenaControllerSpace:
    """The controller vector of one body: ``n_in`` sensors, ``n_out`` wheels.

    Attributes:
        body_type: ``(wheels, sensors)``, the key of the controller archive: two bodies of one
            type have controllers of one shape.
    """

    n_in: int
    n_out: int
    recurrent: bool = True
    n_hidden: int = HIDDEN

    @property
    def size(self) -> int:
        return elman_n_params(self.n_in, self.n_hidden, self.n_out, self.recurrent)

    @property
    def body_type(self) -> tuple[int, int]:
        return self.n_out, self.n_in

    def weights(self, x: np.ndarray) -> np.ndarray:
        """The network weights of the normalised vector ``x`` (the identity map, checked)."""
        w = np.asarray(x, dtype=float).ravel()
        if w.shape != (self.size,):
            raise ValueError(f"controller vector has {w.size} entries, this body needs {self.size}")
        return w

    def blocks(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The vector cut into the network's named blocks (copies, in vector order)."""
        ni, nh, no = self.n_in + 1, self.n_hidden, self.n_out
        shapes: list[tuple[str, tuple[int, ...]]] = [("w_ih", (nh, ni)), ("w_ho", (no, nh))]
        if self.recurrent:
            shapes += [("w_hc", (nh,)), ("w_cc", (nh,)), ("w_ch", (nh, nh)), ("w_bc", (nh,))]
        shapes += [("w_bo", (no,)), ("b_in", (ni,)), ("b_h", (nh,))]
        if self.recurrent:
            shapes += [("b_c", (nh,))]
        shapes += [("b_o", (no,))]
        w = self.weights(x)
        out: dict[str, np.ndarray] = {}
        k = 0
        for name, shape in shapes:
            n = int(np.prod(shape))
            out[name] = w[k:k + n].reshape(shape).copy()
            k += n
        return out

    def join(self, blocks: dict[str, np.ndarray]) -> np.ndarray:
        """The inverse of ``blocks``."""
        names = ["w_ih", "w_ho"] + (["w_hc", "w_cc", "w_ch", "w_bc"] if self.recurrent else [])
        names += ["w_bo", "b_in", "b_h"] + (["b_c"] if self.recurrent else []) + ["b_o"]
        return np.concatenate([np.asarray(blocks[n], dtype=float).ravel() for n in names])


def controller_space(robot: RobotSpec, recurrent: bool = True) -> ArenaControllerSpace:
    """The controller space of a ``RobotSpec``: inputs follow its sensors, outputs its wheels."""
    return ArenaControllerSpace(robot.n_sensors, robot.n_wheels, recurrent)


def inherit_controller(parent_space: ArenaControllerSpace, parent_x: np.ndarray,
                       child_space: ArenaControllerSpace) -> np.ndarray:
    """A start for the child's controller from a parent's: every weight both networks have
    (hidden and context weights, sensor ``i``'s inputs for ``i`` below both sensor counts,
    wheel ``j``'s outputs likewise, the bias input's weights) is copied; weights only the child
    has start at 0, so a new wheel starts idle (its output is ``phi(0) = 0``) and a new sensor
    starts ignored. Same type: the parent's vector itself."""
    if parent_space == child_space:
        return np.asarray(parent_x, dtype=float).copy()
    if parent_space.recurrent != child_space.recurrent or parent_space.n_hidden != child_space.n_hidden:
        return np.zeros(child_space.size)
    p = parent_space.blocks(parent_x)
    c = child_space.blocks(np.zeros(child_space.size))
    si, so = min(parent_space.n_in, child_space.n_in), min(parent_space.n_out, child_space.n_out)
    for name in c:
        if name in ("w_ih",):
            c[name][:, :si] = p[name][:, :si]
            c[name][:, -1] = p[name][:, -1]  # the bias input's column
        elif name == "b_in":
            c[name][:si] = p[name][:si]
            c[name][-1] = p[name][-1]
        elif name in ("w_ho",):
            c[name][:so] = p[name][:so]
        elif name in ("w_bo", "b_o"):
            c[name][:so] = p[name][:so]
        else:
            c[name] = p[name]
    return child_space.join(c)
