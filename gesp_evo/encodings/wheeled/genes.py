"""The wheeled genome's genes and the bounds they live in (metres, radians).

A wheel gene names its side, where along that side it sits and its radius; a sensor gene a
point of the chassis outline, its yaw and its range (see ``gesp_evo.encodings.wheeled``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# -- limits (metres, radians) ------------------------------------------------------------------

# -- limits (metres, radians) ------------------------------------------------------------------
LENGTH = (0.10, 0.20)

WIDTH = (0.08, 0.18)

HEIGHT = 0.05

WHEEL_RADIUS = (0.015, 0.05)

SENSOR_YAW = (-math.pi / 3, math.pi / 3)

SENSOR_RANGE = (0.2, 1.0)

WHEELS = (2, 6)

SENSORS = (1, 4)

SIDES = ("left", "right")


@dataclass(frozen=True)
class WheelGene:
    """One driven wheel: ``side`` (left/right), ``position`` along it in [-1, 1] (rear to
    front), ``radius`` (m)."""

    side: str
    position: float
    radius: float


@dataclass(frozen=True)
class SensorGene:
    """One distance sensor: ``outline`` in [0, 1) (perimeter fraction, counter-clockwise from
    the front centre), ``yaw`` relative to the outward normal there, ``range`` (m)."""

    outline: float
    yaw: float
    range: float
