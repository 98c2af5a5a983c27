"""Distance sensors as batched ray casts in the chassis frame.

All rays of all sensors go to PyBullet in one ``rayTestBatch`` call with the chassis as parent,
so Bullet itself maps the precomputed local rays to world coordinates; the per-step Python work
is one call and a few array operations.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gesp_evo.environments.arena.robot import DistanceSensorSpec


class RaySensors:
    """Reads every distance sensor of one robot; ``read()`` returns a float32 vector.

    ``body`` may be reassigned when the robot is respawned (the rays are in its frame)."""

    def __init__(self, p: Any, body: int, sensors: tuple[DistanceSensorSpec, ...]) -> None:
        self.body = body
        self._ray = p.rayTestBatch  # bound once: BulletClient builds a partial per attribute access
        froms, tos, owner, ranges = [], [], [], []
        for k, s in enumerate(sensors):
            origin = np.asarray(s.position, dtype=float)
            for d in s.ray_directions():
                froms.append(origin.tolist())
                tos.append((origin + s.range * d).tolist())
                owner.append(k)
                ranges.append(s.range)
        self._froms = np.asarray(froms, dtype=float).reshape(-1, 3)
        self._tos = np.asarray(tos, dtype=float).reshape(-1, 3)
        self._owner = np.asarray(owner, dtype=np.int64)
        self._ranges = np.asarray(ranges, dtype=float)
        self.n = len(sensors)
        self.max_range = max((s.range for s in sensors), default=1.0)
        self._per_sensor = [np.flatnonzero(self._owner == k) for k in range(self.n)]

    def read(self) -> np.ndarray:
        """Distance to the nearest hit per sensor (m), 0 when nothing is within range."""
        out = np.zeros(self.n, dtype=np.float32)
        if self.n == 0:
            return out
        hits = self._ray(self._froms, self._tos, parentObjectUniqueId=self.body,
                         parentLinkIndex=-1, numThreads=1)
        dist = np.full(len(hits), np.inf)
        for r, h in enumerate(hits):
            if h[0] >= 0 and h[0] != self.body:
                dist[r] = h[2] * self._ranges[r]
        for k, idx in enumerate(self._per_sensor):
            d = dist[idx].min()
            out[k] = d if d != np.inf else 0.0
        return out
