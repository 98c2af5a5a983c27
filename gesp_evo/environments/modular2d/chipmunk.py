"""Chipmunk's C entry points for the 2D world's hot loops: cffi accessors and the compiled loop.

pymunk's Python properties cost about four times a direct call of Chipmunk's C accessor, so
the servo drivers (:mod:`servo`) read and set bodies through the accessors below when this
pymunk build exposes them (``RAW``), read every body's spin in one batched call when pymunk
has ``pymunk.batch`` (``BATCH``), and run whole frames in the compiled ``_servo.c`` when the
install built it (``COMPILED``). Each flag falls back to a slower path with the same results.
"""

from __future__ import annotations

import logging
from typing import Any

try:  # Chipmunk's C accessors: ~4x cheaper per call than pymunk's Python properties.
    from pymunk._chipmunk_cffi import lib as _cp

    GET_ANGLE = _cp.cpBodyGetAngle
    GET_AVEL = _cp.cpBodyGetAngularVelocity
    GET_POS = _cp.cpBodyGetPosition
    GET_VEL = _cp.cpBodyGetVelocity
    SET_RATE = _cp.cpSimpleMotorSetRate
    SPACE_STEP = _cp.cpSpaceStep
    RAW = True
except (ImportError, AttributeError):  # pragma: no cover - other pymunk builds
    GET_ANGLE = GET_AVEL = GET_POS = GET_VEL = SET_RATE = SPACE_STEP = None
    RAW = False
try:  # the compiled servo loop (built by setup.py when a C compiler is there; optional)
    from pymunk._chipmunk_cffi import ffi as _ffi

    from gesp_evo.environments.modular2d._servo import ServoLoop

    COMPILED = RAW
except ImportError:  # pragma: no cover - installs without a compiler
    ServoLoop = None
    COMPILED = False
#: True when this install carries the compiled servo loop (``_servo.c``) and the world runs it;
#: False when every episode runs the Python fallback (same results, slower: docs/benchmarks.md).
COMPILED_LOOP: bool = COMPILED
_FALLBACK_WARNED = False


def warn_fallback_once() -> None:
    """Say once per process that the slow loop runs, and how to get the fast one."""
    global _FALLBACK_WARNED
    if not _FALLBACK_WARNED:
        _FALLBACK_WARNED = True
        logging.getLogger(__name__).warning(
            "the 2D world runs its Python servo loop (same results, several times slower): "
            "install a binary wheel of gesp-evo, or reinstall with a C compiler on PATH")

try:  # one C call that reads every body's angle and spin (pymunk >= 6.6)
    from pymunk import batch

    SPIN_FIELDS = batch.BodyFields.ANGLE | batch.BodyFields.ANGULAR_VELOCITY
    BATCH = RAW
except (ImportError, AttributeError):  # pragma: no cover
    batch = SPIN_FIELDS = None  # type: ignore[assignment]
    BATCH = False


def address(x: Any) -> int:
    """A cffi pointer as the integer the compiled loop takes."""
    return int(_ffi.cast("uintptr_t", x))


_SERVO_FUNCTIONS: list[int] = []


def servo_functions() -> list[int]:
    """The Chipmunk entry points the compiled loop calls, looked up once per process."""
    if not _SERVO_FUNCTIONS:
        _SERVO_FUNCTIONS.extend(address(_ffi.addressof(_cp, name)) for name in (
            "cpSpaceStep", "cpBodyGetAngle", "cpBodyGetAngularVelocity", "cpBodyGetPosition",
            "cpBodyGetVelocity", "cpSimpleMotorSetRate", "cpBodySetPosition", "cpBodySetAngle",
            "cpBodySetVelocity", "cpBodySetAngularVelocity", "cpSpaceSetIterations"))
    return _SERVO_FUNCTIONS


#: Look-ahead of one step (see ``env``'s module docstring, "Step order").
DT = 1.0 / 50.0


def ahead(body: Any, dt: float = DT) -> float:
    """A body's angle as Box2D would report it at this point of the step (angle + w*dt)."""
    return body.angle + body.angular_velocity * dt
