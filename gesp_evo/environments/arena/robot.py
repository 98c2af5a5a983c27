"""``RobotSpec``: a wheeled robot with distance sensors, as frozen data, and its PyBullet builder.

The paper's robot (an evolved ARE body, ``model0.ttm``) is not public, so the default is the
substitute described in docs/arena.md ("The robot"): a 0.20 x 0.15 x 0.06 m chassis of about 0.43 kg,
four 3 cm wheels (skid steer) velocity-controlled up to 10 rad/s with 0.183 N m, and two
forward-facing time-of-flight sensors of 1 m range and 0.218 rad opening (the ARE proximity
sensor's angle), turned +-12.5 degrees so the two readings differ.

Frames: the chassis frame has +x forward, +y left, +z up, origin at the chassis centre (which is
also the robot's "root" position used for coverage). Positive wheel speed drives forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class WheelSpec:
    """One driven wheel: its centre in the chassis frame, axis along the chassis y axis."""

    position: tuple[float, float, float]
    radius: float = 0.03
    width: float = 0.01
    mass: float = 0.02
    max_speed: float = 10.0  # rad/s at action 1.0
    max_torque: float = 0.183  # N m
    friction: float = 1.0


@dataclass(frozen=True)
class DistanceSensorSpec:
    """A ray-cast distance sensor: ``rays`` rays fanned over ``opening`` (rad, full angle) in the
    horizontal plane of the chassis, centred on ``yaw``. The reading is the distance to the nearest
    hit, or 0 when no ray hits within ``range`` (ARE's convention, so 'nothing' and 'touching'
    both read about 0)."""

    position: tuple[float, float, float]
    yaw: float = 0.0
    range: float = 1.0
    opening: float = 0.218
    rays: int = 5

    def ray_directions(self) -> np.ndarray:
        """Unit directions (rays, 3) in the chassis frame."""
        if self.rays == 1:
            angles = np.array([self.yaw])
        else:
            angles = self.yaw + np.linspace(-self.opening / 2, self.opening / 2, self.rays)
        return np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)


def _default_wheels() -> tuple[WheelSpec, ...]:
    # front-left, front-right, rear-left, rear-right: the order of the action vector
    y = 0.075 + 0.003 + 0.005
    return tuple(WheelSpec(position=(x, s * y, -0.01)) for x in (0.06, -0.06) for s in (1, -1))


def _default_sensors() -> tuple[DistanceSensorSpec, ...]:
    a = math.radians(12.5)
    return (
        DistanceSensorSpec(position=(0.101, 0.04, 0.0), yaw=a),
        DistanceSensorSpec(position=(0.101, -0.04, 0.0), yaw=-a),
    )


@dataclass(frozen=True)
class RobotSpec:
    """A wheeled robot: chassis box, driven wheels, distance sensors, optional passive caster.

    ``caster`` adds a frictionless ball under the rear of the chassis (for two-wheel designs);
    ``caster_radius`` sizes it. All lengths in m, masses in kg.
    """

    chassis_size: tuple[float, float, float] = (0.20, 0.15, 0.06)
    chassis_mass: float = 0.35
    wheels: tuple[WheelSpec, ...] = field(default_factory=_default_wheels)
    sensors: tuple[DistanceSensorSpec, ...] = field(default_factory=_default_sensors)
    caster: bool = False
    caster_position: tuple[float, float] = (-0.08, 0.0)
    caster_radius: float = 0.02

    def __post_init__(self) -> None:
        def positive(name: str, v: float) -> None:
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"robot.{name} must be a positive number, got {v!r}")

        for i, size in enumerate(self.chassis_size):
            positive(f"chassis_size[{i}]", size)
        positive("chassis_mass", self.chassis_mass)
        if not self.wheels:
            raise ValueError("robot.wheels must hold at least one wheel")
        for i, w in enumerate(self.wheels):
            for name in ("radius", "width", "mass", "max_speed", "max_torque"):
                positive(f"wheels[{i}].{name}", getattr(w, name))
        for i, s in enumerate(self.sensors):
            positive(f"sensors[{i}].range", s.range)
            if s.rays < 1:
                raise ValueError(f"robot.sensors[{i}].rays must be >= 1, got {s.rays}")
        if self.caster:
            positive("caster_radius", self.caster_radius)

    @classmethod
    def default(cls) -> RobotSpec:
        """The four-wheel, two-sensor substitute (docs/arena.md, "The robot")."""
        return cls()

    @property
    def n_wheels(self) -> int:
        return len(self.wheels)

    @property
    def n_sensors(self) -> int:
        return len(self.sensors)

    @property
    def ride_height(self) -> float:
        """Height of the chassis centre when all wheels (and the caster) touch a flat floor."""
        return max(w.radius - w.position[2] for w in self.wheels)

    def footprint_half_extents(self) -> tuple[float, float]:
        """Half extents (x, y) of the rectangle covering chassis and wheels seen from above."""
        hx, hy = self.chassis_size[0] / 2, self.chassis_size[1] / 2
        for w in self.wheels:
            hx = max(hx, abs(w.position[0]) + w.radius)
            hy = max(hy, abs(w.position[1]) + w.width / 2)
        return hx, hy

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe form (for stores and task specs)."""
        from dataclasses import asdict

        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RobotSpec:
        d = dict(d)
        d["wheels"] = tuple(
            WheelSpec(**{**w, "position": tuple(w["position"])}) for w in d.get("wheels", ())
        )
        d["sensors"] = tuple(
            DistanceSensorSpec(**{**s, "position": tuple(s["position"])})
            for s in d.get("sensors", ())
        )
        for k in ("chassis_size", "caster_position"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**d)


class RobotBuilder:
    """Creates the robot in one bullet client: collision shapes once, bodies on demand.

    Spawning a fresh body for every episode (instead of restoring a saved state) is what makes
    episodes bit-identical to a fresh process: a new body has no contact caches, and its
    broadphase proxies sort after every static one, as in the first build.
    """

    def __init__(self, p: Any, spec: RobotSpec, *, visual: bool = False) -> None:
        self.p = p
        self.spec = spec
        hx, hy, hz = (s / 2 for s in spec.chassis_size)
        self._base_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[hx, hy, hz])
        self._base_vis = (p.createVisualShape(p.GEOM_BOX, halfExtents=[hx, hy, hz],
                                              rgbaColor=[0.2, 0.4, 0.8, 1]) if visual else -1)
        # cylinders are along z in their own frame: turn them so the axis lies along y
        axis_y = p.getQuaternionFromEuler([math.pi / 2, 0, 0])
        links: dict[str, list[Any]] = {k: [] for k in (
            "linkMasses", "linkCollisionShapeIndices", "linkVisualShapeIndices", "linkPositions",
            "linkOrientations", "linkInertialFramePositions", "linkInertialFrameOrientations",
            "linkParentIndices", "linkJointTypes", "linkJointAxis")}

        def add(mass: float, col: int, vis: int, pos: list[float], joint: int,
                axis: list[float]) -> None:
            links["linkMasses"].append(mass)
            links["linkCollisionShapeIndices"].append(col)
            links["linkVisualShapeIndices"].append(vis)
            links["linkPositions"].append(pos)
            links["linkOrientations"].append([0, 0, 0, 1])
            links["linkInertialFramePositions"].append([0, 0, 0])
            links["linkInertialFrameOrientations"].append([0, 0, 0, 1])
            links["linkParentIndices"].append(0)
            links["linkJointTypes"].append(joint)
            links["linkJointAxis"].append(axis)

        for w in spec.wheels:
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=w.radius, height=w.width,
                                         collisionFrameOrientation=axis_y)
            vis = (p.createVisualShape(p.GEOM_CYLINDER, radius=w.radius, length=w.width,
                                       visualFrameOrientation=axis_y,
                                       rgbaColor=[0.1, 0.1, 0.1, 1]) if visual else -1)
            add(w.mass, col, vis, list(w.position), p.JOINT_REVOLUTE, [0, 1, 0])
        if spec.caster:
            cz = -(spec.ride_height - spec.caster_radius)
            col = p.createCollisionShape(p.GEOM_SPHERE, radius=spec.caster_radius)
            vis = (p.createVisualShape(p.GEOM_SPHERE, radius=spec.caster_radius,
                                       rgbaColor=[0.6, 0.6, 0.6, 1]) if visual else -1)
            add(0.017, col, vis, [spec.caster_position[0], spec.caster_position[1], cz],
                p.JOINT_FIXED, [0, 0, 1])
        self._links = links
        self.wheels = list(range(spec.n_wheels))

    def spawn(self, pose: tuple[float, float, float]) -> int:
        """A new robot body resting on the floor at ``pose`` (x, y, yaw); returns its id."""
        p, spec = self.p, self.spec
        x, y, yaw = pose
        body = p.createMultiBody(
            baseMass=spec.chassis_mass,
            baseCollisionShapeIndex=self._base_col,
            baseVisualShapeIndex=self._base_vis,
            basePosition=[x, y, spec.ride_height + 1e-4],
            baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]),
            **self._links,
        )
        for j, w in zip(self.wheels, spec.wheels, strict=True):
            p.changeDynamics(body, j, lateralFriction=w.friction, rollingFriction=0.0,
                             spinningFriction=0.0, linearDamping=0.0, angularDamping=0.0)
        if spec.caster:
            p.changeDynamics(body, spec.n_wheels, lateralFriction=0.0, rollingFriction=0.0,
                             spinningFriction=0.0)
        p.changeDynamics(body, -1, lateralFriction=0.5, linearDamping=0.0, angularDamping=0.0)
        # release the default joint motors; the env commands every wheel every control step
        n = len(self.wheels)
        p.setJointMotorControlArray(body, self.wheels, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * n, forces=[0.0] * n)
        return body
