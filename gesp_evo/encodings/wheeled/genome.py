"""``WheeledGenome``: the wheeled-robot genome, its random draw, mutation and stored form.

The genes are in ``genes``, the repair ``decode`` runs in ``layout`` (see
``gesp_evo.encodings.wheeled`` for the whole encoding). Randomness comes only from the Generator
passed to ``random``/``mutate``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gesp_evo.encodings.base import check_keys
from gesp_evo.encodings.wheeled.genes import (
    LENGTH,
    SENSOR_RANGE,
    SENSOR_YAW,
    SENSORS,
    SIDES,
    WHEEL_RADIUS,
    WHEELS,
    WIDTH,
    SensorGene,
    WheelGene,
)
from gesp_evo.encodings.wheeled.layout import decode_wheeled
from gesp_evo.environments.arena.robot import RobotSpec
from gesp_evo.errors import EncodingError

#: mutation: each continuous gene moves with this probability by N(0, SIGMA * its range)
MUTATION_RATE = 0.3

SIGMA = 0.1

#: probability of each structural change (add/remove a wheel, add/remove a sensor)
STRUCTURE_RATE = 0.1

#: probability that a wheel changes side
SIDE_FLIP_RATE = 0.05


def _check_count(name: str, n: int, lo: int, hi: int, limits: tuple[int, int]) -> None:
    if not (lo <= n <= hi):
        raise EncodingError(f"{name}: a wheeled body needs {lo}-{hi} {name}, got {n}")
    if not (limits[0] <= n <= limits[1]):
        raise EncodingError(f"{name}: this genome allows {limits[0]}-{limits[1]} {name}, got {n}")


def _check_range(name: str, value: Any, bounds: tuple[float, float]) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise EncodingError(f"{name}: must be a number, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and bounds[0] <= v <= bounds[1]):
        raise EncodingError(f"{name}: must be within [{bounds[0]:g}, {bounds[1]:g}], got {value!r}")
    return v


def check_limits(wheels: Sequence[int] = WHEELS, sensors: Sequence[int] = SENSORS
                 ) -> tuple[tuple[int, int], tuple[int, int]]:
    """Validate configured part-count limits (``task.genome.params``) against the hard ones.

    Raises:
        EncodingError: naming ``wheels`` or ``sensors``.
    """
    out = []
    for name, given, (lo, hi) in (("wheels", wheels, WHEELS), ("sensors", sensors, SENSORS)):
        if (isinstance(given, str) or not isinstance(given, Sequence) or len(given) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) for v in given)):
            raise EncodingError(f"{name}: give [min, max] as two integers, got {given!r}")
        a, b = int(given[0]), int(given[1])
        if not (lo <= a <= b <= hi):
            raise EncodingError(f"{name}: [min, max] must lie within {lo}-{hi} with min <= max, "
                                f"got [{a}, {b}]")
        out.append((a, b))
    return out[0], out[1]


@dataclass(frozen=True)
class WheeledGenome:
    """A wheeled-robot body (see the module docstring). Immutable; ``decode`` is pure.

    ``wheel_limits`` and ``sensor_limits`` bound the part counts ``mutate`` may reach (the
    config's ``task.genome.params``), within the hard 2-6 wheels and 1-4 sensors.
    """

    kind: ClassVar[str] = "wheeled"
    #: the task family whose bodies this encoding decodes (config validation reads it)
    task: ClassVar[str] = "arena"

    length: float
    width: float
    wheels: tuple[WheelGene, ...]
    sensors: tuple[SensorGene, ...]
    wheel_limits: tuple[int, int] = WHEELS
    sensor_limits: tuple[int, int] = SENSORS

    def __post_init__(self) -> None:
        check_limits(self.wheel_limits, self.sensor_limits)
        _check_count("wheels", len(self.wheels), *WHEELS, self.wheel_limits)
        _check_count("sensors", len(self.sensors), *SENSORS, self.sensor_limits)
        _check_range("length", self.length, LENGTH)
        _check_range("width", self.width, WIDTH)
        for i, w in enumerate(self.wheels):
            if w.side not in SIDES:
                raise EncodingError(f"wheels[{i}].side: must be 'left' or 'right', got {w.side!r}")
            _check_range(f"wheels[{i}].position", w.position, (-1.0, 1.0))
            _check_range(f"wheels[{i}].radius", w.radius, WHEEL_RADIUS)
        for i, s in enumerate(self.sensors):
            if not (isinstance(s.outline, int | float) and 0.0 <= s.outline < 1.0):
                raise EncodingError(f"sensors[{i}].outline: must be within [0, 1), got "
                                    f"{s.outline!r}")
            _check_range(f"sensors[{i}].yaw", s.yaw, SENSOR_YAW)
            _check_range(f"sensors[{i}].range", s.range, SENSOR_RANGE)

    # -- the genome contract -------------------------------------------------------------------
    @classmethod
    def check_params(cls, *, wheels: Sequence[int] = WHEELS, sensors: Sequence[int] = SENSORS
                     ) -> None:
        """Validate ``random``'s keyword arguments (a config's ``task.genome.params``) before a
        run starts. Raises ``EncodingError`` naming the field, ``TypeError`` for unknown ones."""
        check_limits(wheels, sensors)

    @classmethod
    def random(cls, rng: np.random.Generator, *, wheels: Sequence[int] = WHEELS,
               sensors: Sequence[int] = SENSORS) -> WheeledGenome:
        """Uniform draws inside the limits; the first two wheels go left and right so a fresh
        body can steer without any repair."""
        wl, sl = check_limits(wheels, sensors)
        length = float(rng.uniform(*LENGTH))
        width = float(rng.uniform(*WIDTH))
        n_w = int(rng.integers(wl[0], wl[1] + 1))
        n_s = int(rng.integers(sl[0], sl[1] + 1))
        ws = tuple(_random_wheel(rng, SIDES[i] if i < 2 else None) for i in range(n_w))
        ss = tuple(_random_sensor(rng) for _ in range(n_s))
        return cls(length, width, ws, ss, wl, sl)

    def mutate(self, rng: np.random.Generator) -> WheeledGenome:
        """Gaussian steps on the continuous genes (each with probability ``MUTATION_RATE``,
        step ``SIGMA`` times the gene's range, clipped; ``outline`` wraps around), a rare side
        flip per wheel, then at most one added and one removed wheel and sensor (each with
        probability ``STRUCTURE_RATE``, within the genome's limits)."""

        def step(v: float, bounds: tuple[float, float]) -> float:
            if rng.random() < MUTATION_RATE:
                v = v + float(rng.normal(0.0, SIGMA * (bounds[1] - bounds[0])))
            return float(min(max(v, bounds[0]), bounds[1]))

        length = step(self.length, LENGTH)
        width = step(self.width, WIDTH)
        wheels = []
        for w in self.wheels:
            side = w.side
            if rng.random() < SIDE_FLIP_RATE:
                side = "right" if side == "left" else "left"
            wheels.append(WheelGene(side, step(w.position, (-1.0, 1.0)),
                                    step(w.radius, WHEEL_RADIUS)))
        sensors = []
        for s in self.sensors:
            outline = s.outline
            if rng.random() < MUTATION_RATE:
                outline = float((outline + rng.normal(0.0, SIGMA)) % 1.0)
                if outline >= 1.0:  # -1e-18 % 1.0 == 1.0 in floating point
                    outline = 0.0
            sensors.append(SensorGene(outline, step(s.yaw, SENSOR_YAW),
                                      step(s.range, SENSOR_RANGE)))
        if rng.random() < STRUCTURE_RATE and len(wheels) < self.wheel_limits[1]:
            wheels.append(_random_wheel(rng, None))
        if rng.random() < STRUCTURE_RATE and len(wheels) > self.wheel_limits[0]:
            del wheels[int(rng.integers(len(wheels)))]
        if rng.random() < STRUCTURE_RATE and len(sensors) < self.sensor_limits[1]:
            sensors.append(_random_sensor(rng))
        if rng.random() < STRUCTURE_RATE and len(sensors) > self.sensor_limits[0]:
            del sensors[int(rng.integers(len(sensors)))]
        return WheeledGenome(length, width, tuple(wheels), tuple(sensors), self.wheel_limits,
                             self.sensor_limits)

    def decode(self) -> RobotSpec:
        """The body this genome sketches, repaired so it builds and stands (module docstring)."""
        return decode_wheeled(self)

    @property
    def body_type(self) -> tuple[int, int]:
        """(wheels, sensors): what sizes the controller, the key of the controller archive."""
        return len(self.wheels), len(self.sensors)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "length": self.length,
            "width": self.width,
            "wheels": [{"side": w.side, "position": w.position, "radius": w.radius}
                       for w in self.wheels],
            "sensors": [{"outline": s.outline, "yaw": s.yaw, "range": s.range}
                        for s in self.sensors],
            "limits": {"wheels": list(self.wheel_limits), "sensors": list(self.sensor_limits)},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> WheeledGenome:
        """Rebuild from ``to_dict`` output.

        Raises:
            EncodingError: one line naming the field (``wheels``, ``wheels[2].radius``, ...).
        """
        check_keys(d, {"kind", "length", "width", "wheels", "sensors", "limits"}, "wheeled genome")
        if d.get("kind") != cls.kind:
            raise EncodingError(f"kind: expected {cls.kind!r}, got {d.get('kind')!r}")
        for key in ("length", "width", "wheels", "sensors"):
            if key not in d:
                raise EncodingError(f"{key}: missing")
        limits = d.get("limits") or {}
        check_keys(limits, {"wheels", "sensors"}, "limits")
        wl, sl = check_limits(limits.get("wheels", WHEELS), limits.get("sensors", SENSORS))
        wheels, sensors = [], []
        for name, items, keys in (("wheels", d["wheels"], {"side", "position", "radius"}),
                                  ("sensors", d["sensors"], {"outline", "yaw", "range"})):
            if not isinstance(items, list | tuple):
                raise EncodingError(f"{name}: must be a list, got {type(items).__name__}")
            for i, item in enumerate(items):
                check_keys(item, keys, f"{name}[{i}]")
                missing = sorted(keys - set(item))
                if missing:
                    raise EncodingError(f"{name}[{i}].{missing[0]}: missing")
                if name == "wheels":
                    wheels.append(WheelGene(item["side"], item["position"], item["radius"]))
                else:
                    sensors.append(SensorGene(item["outline"], item["yaw"], item["range"]))
        return cls(d["length"], d["width"], tuple(wheels), tuple(sensors), wl, sl)


def _random_wheel(rng: np.random.Generator, side: str | None) -> WheelGene:
    s = SIDES[int(rng.integers(2))] if side is None else side
    return WheelGene(s, float(rng.uniform(-1.0, 1.0)), float(rng.uniform(*WHEEL_RADIUS)))


def _random_sensor(rng: np.random.Generator) -> SensorGene:
    outline = float(rng.uniform(0.0, 1.0))
    return SensorGene(outline if outline < 1.0 else 0.0, float(rng.uniform(*SENSOR_YAW)),
                      float(rng.uniform(*SENSOR_RANGE)))
