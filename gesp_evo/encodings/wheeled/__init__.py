"""``WheeledGenome``: an evolvable wheeled-robot body for the exploration arenas.

The genome is a short list of parts: a chassis (length along x, width along y; the height is
fixed), 2-6 driven wheels and 1-4 distance sensors. Its genes say what a designer would sketch,
not where things end up exactly: a wheel names its side (left/right), where along that side it
sits (``position`` in [-1, 1], rear to front) and its radius; a sensor names a point of the
chassis outline (``outline`` in [0, 1), the fraction of the perimeter walked counter-clockwise
from the middle of the front face), its yaw relative to that face's outward normal, and its
range. ``decode`` turns that sketch into a ``RobotSpec`` that can always be built and always
stands, repairing layouts that would not, so that no genome can crash or topple the simulator.

Why repair in ``decode`` rather than reject in ``mutate``: every genome then has a body, the
learner never wastes an evaluation on a reject, and the genome itself stays exactly what was
stored (``to_dict``/``from_dict`` round-trip bit for bit; the repair is a pure function of it).

The encoding in three files: ``genes`` (the parts and their bounds), ``genome``
(``WheeledGenome``: random draws, mutation, the stored form) and ``layout`` (what ``decode``
repairs, step by step). Randomness comes only from the Generator passed to
``random``/``mutate``.
"""

from gesp_evo.encodings.wheeled.genes import (
    HEIGHT,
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
from gesp_evo.encodings.wheeled.genome import (
    MUTATION_RATE,
    SIDE_FLIP_RATE,
    SIGMA,
    STRUCTURE_RATE,
    WheeledGenome,
    check_limits,
)
from gesp_evo.encodings.wheeled.layout import (
    CASTER_MASS,
    CASTER_RADIUS,
    CHASSIS_DENSITY,
    FLOOR_CLEARANCE,
    SENSOR_CLEARANCE,
    STABILITY_MARGIN,
    WHEEL_GAP,
    WHEEL_MASS,
    WHEEL_SPACING,
    WHEEL_WIDTH,
    decode_wheeled,
    sensors_clear,
    side_capacity,
    stability_margin,
)

__all__ = [
    # the genome
    "WheeledGenome",
    "WheelGene",
    "SensorGene",
    "check_limits",
    # the genes' bounds and the mutation's rates
    "HEIGHT",
    "LENGTH",
    "SENSORS",
    "SENSOR_RANGE",
    "SENSOR_YAW",
    "SIDES",
    "WHEELS",
    "WHEEL_RADIUS",
    "WIDTH",
    "MUTATION_RATE",
    "SIDE_FLIP_RATE",
    "SIGMA",
    "STRUCTURE_RATE",
    # the layout repair and its constants
    "decode_wheeled",
    "sensors_clear",
    "side_capacity",
    "stability_margin",
    "CASTER_MASS",
    "CASTER_RADIUS",
    "CHASSIS_DENSITY",
    "FLOOR_CLEARANCE",
    "SENSOR_CLEARANCE",
    "STABILITY_MARGIN",
    "WHEEL_GAP",
    "WHEEL_MASS",
    "WHEEL_SPACING",
    "WHEEL_WIDTH",
]
