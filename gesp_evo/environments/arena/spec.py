"""``ArenaSpec``: an exploration arena as data (a YAML file), validated before any simulator exists.

An arena is a square floor of side ``size`` centred on the origin, cut into ``grid`` x ``grid``
coverage cells, with walls (vertical boxes built on floor segments), obstacles (boxes, cylinders,
or triangle meshes read with trimesh), a start pose and the timing of an episode. A new arena
needs a YAML file and nothing else::

    name: my_arena
    size: 2.0            # m, side of the square
    grid: 8              # coverage cells per side
    t_max: 30.0          # simulated seconds per episode
    control_dt: 0.1      # s between controller updates
    physics_dt: 0.01     # s per Bullet step (control_dt must be a multiple)
    floor_friction: 1.0
    solver_iterations: 10  # Bullet constraint-solver iterations per step
    start: {x: 0.0, y: 0.0, yaw: 0.0}
    walls:
      - {from: [-1.0, 0.985], to: [1.0, 0.985], thickness: 0.03, height: 0.15}
    obstacles:
      - {type: box, position: [0.5, 0.5], size: [0.1, 0.1, 0.1], yaw: 0.3}
      - {type: cylinder, position: [-0.5, 0.5], radius: 0.05, height: 0.1}
      - {type: mesh, file: meshes/boulder.obj, position: [0.0, -0.5], yaw: 0.0, scale: 1.0}

Physics step. The paper's scene ran Bullet at 0.005 s (20 substeps per 0.1 s control step). The
default here is 0.01 s (10 substeps) with 10 solver iterations: a 30 s evaluation then costs
about 0.15-0.2 s of one core instead of 0.3-0.4 s, which keeps the 0.3 s budget on a loaded
machine. The robot moves at most 3 mm per substep at its 0.3 m/s top speed, no more than the
thinnest (3 mm) wall, and the wall tests (random controllers ramming walls at full speed) pass
at both 0.005 and 0.01. Set ``physics_dt: 0.005`` (or the env's ``physics_dt=0.005``) for the
paper's value; ``benchmarks/arena_throughput.py --compare`` measures both side by side.

Every mistake is an ``ArenaSpecError`` whose one-line message names the file and the field, so
the CLI can print it without a traceback. Validation reads mesh files (to reject missing files and
non-meshes) but never connects to PyBullet, so a bad file leaves nothing half-built.
"""

from __future__ import annotations

import logging
import math
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from gesp_evo.environments.arena import geometry
from gesp_evo.errors import ArenaSpecError

log = logging.getLogger(__name__)

#: Slack (m) allowed when checking that geometry lies inside the square, for rounded coordinates.
_EDGE_TOL = 1e-6


Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class Wall(_Model):
    """A vertical box on the floor segment ``from -> to`` (no end caps), centred on the segment."""

    from_: tuple[Finite, Finite] = Field(alias="from")
    to: tuple[Finite, Finite]
    thickness: Positive = 0.003
    height: Positive = 0.15

    @model_validator(mode="after")
    def _not_degenerate(self) -> Wall:
        if math.hypot(self.to[0] - self.from_[0], self.to[1] - self.from_[1]) <= 1e-9:
            raise ValueError("zero length ('from' equals 'to')")
        return self

    @property
    def length(self) -> float:
        return math.hypot(self.to[0] - self.from_[0], self.to[1] - self.from_[1])

    @property
    def yaw(self) -> float:
        return math.atan2(self.to[1] - self.from_[1], self.to[0] - self.from_[0])

    @property
    def centre(self) -> Vec2:
        return ((self.from_[0] + self.to[0]) / 2, (self.from_[1] + self.to[1]) / 2)

    def footprint(self) -> np.ndarray:
        """Floor polygon (4, 2)."""
        return geometry.segment_rectangle(self.from_, self.to, self.thickness)


class BoxObstacle(_Model):
    """A static box standing on the floor: ``position`` is its centre on the floor."""

    type: Literal["box"]
    position: tuple[Finite, Finite]
    size: tuple[Positive, Positive, Positive]
    yaw: Finite = 0.0

    def footprint(self) -> np.ndarray:
        return geometry.rectangle(*self.position, self.size[0] / 2, self.size[1] / 2, self.yaw)


class CylinderObstacle(_Model):
    """A static upright cylinder standing on the floor."""

    type: Literal["cylinder"]
    position: tuple[Finite, Finite]
    radius: Positive
    height: Positive

    def footprint(self) -> np.ndarray:
        """A 32-gon circumscribing the disc (conservative polygon)."""
        a = np.linspace(0, 2 * math.pi, 32, endpoint=False)
        r = self.radius / math.cos(math.pi / 32)
        return np.stack([self.position[0] + r * np.cos(a), self.position[1] + r * np.sin(a)], 1)


class MeshObstacle(_Model):
    """A static triangle mesh (any format trimesh reads), placed by scaling, turning by ``yaw``
    about the vertical, then shifting by ``position`` (x, y) and ``z``. ``file`` is relative to
    the YAML file. PyBullet gets the exact triangles as static (possibly concave) geometry."""

    type: Literal["mesh"]
    file: str
    position: tuple[Finite, Finite]
    z: Finite = 0.0
    yaw: Finite = 0.0
    scale: Positive | tuple[Positive, Positive, Positive] = 1.0

    _vertices: np.ndarray | None = PrivateAttr(default=None)
    _faces: np.ndarray | None = PrivateAttr(default=None)

    def attach(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        """Store the loaded mesh (world coordinates) after validation."""
        self._vertices = vertices
        self._faces = faces

    @property
    def vertices(self) -> np.ndarray:
        """Vertices (n, 3) in world coordinates; the arena loader fills them."""
        if self._vertices is None:
            raise ArenaSpecError(f"mesh {self.file!r} was not loaded (use load_arena)")
        return self._vertices

    @property
    def faces(self) -> np.ndarray:
        if self._faces is None:
            raise ArenaSpecError(f"mesh {self.file!r} was not loaded (use load_arena)")
        return self._faces

    def transform(self, vertices: np.ndarray) -> np.ndarray:
        """Map file coordinates to world coordinates."""
        scale = np.broadcast_to(np.asarray(self.scale, dtype=float), (3,))
        v = np.asarray(vertices, dtype=float) * scale
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        x = c * v[:, 0] - s * v[:, 1] + self.position[0]
        y = s * v[:, 0] + c * v[:, 1] + self.position[1]
        return np.stack([x, y, v[:, 2] + self.z], axis=1)

    def footprint(self) -> np.ndarray:
        """Convex hull of the mesh projected on the floor (exact for convex meshes)."""
        return geometry.convex_hull_2d(self.vertices[:, :2])


Obstacle = Annotated[BoxObstacle | CylinderObstacle | MeshObstacle, Field(discriminator="type")]


class StartPose(_Model):
    """Where the robot is put down (its chassis centre) and which way it faces (rad)."""

    x: Finite = 0.0
    y: Finite = 0.0
    yaw: Finite = 0.0


class ArenaSpec(_Model):
    """An exploration arena (see the module docstring for the YAML form)."""

    name: str = "arena"
    description: str = ""
    size: Positive = 2.0
    grid: Annotated[int, Field(gt=0, le=1024)] = 8
    t_max: Positive = 30.0
    control_dt: Positive = 0.1
    physics_dt: Positive = 0.01
    floor_friction: NonNegative = 1.0
    solver_iterations: Annotated[int, Field(ge=1, le=1000)] = 10
    start: StartPose = StartPose()
    walls: tuple[Wall, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()

    _source: Path | None = PrivateAttr(default=None)

    @field_validator("grid", mode="before")
    @classmethod
    def _grid_is_int(cls, v: Any) -> Any:
        if isinstance(v, bool) or (isinstance(v, float) and not v.is_integer()):
            raise ValueError(f"must be a positive integer, got {v!r}")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> ArenaSpec:
        half = self.size / 2 + _EDGE_TOL
        ratio = self.control_dt / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"control_dt: {self.control_dt} must be a whole multiple of physics_dt "
                f"({self.physics_dt})"
            )
        if self.t_max < self.control_dt:
            raise ValueError(f"t_max: {self.t_max} is shorter than control_dt ({self.control_dt})")
        for i, w in enumerate(self.walls):
            for end, p in (("from", w.from_), ("to", w.to)):
                if abs(p[0]) > half or abs(p[1]) > half:
                    raise ValueError(
                        f"walls[{i}].{end}: {tuple(p)} lies outside the arena "
                        f"(size {self.size}: |x|, |y| <= {self.size / 2})"
                    )
        for i, o in enumerate(self.obstacles):
            x, y = o.position
            if abs(x) > half or abs(y) > half:
                raise ValueError(
                    f"obstacles[{i}].position: {tuple(o.position)} lies outside the arena "
                    f"(size {self.size}: |x|, |y| <= {self.size / 2})"
                )
        s = self.start
        if abs(s.x) > half or abs(s.y) > half:
            raise ValueError(f"start: ({s.x}, {s.y}) lies outside the arena (size {self.size})")
        for i, w in enumerate(self.walls):
            if geometry.point_in_convex(w.footprint(), (s.x, s.y)):
                raise ValueError(f"start: ({s.x}, {s.y}) lies inside walls[{i}]")
        for i, o in enumerate(self.obstacles):
            if o.type != "mesh" and geometry.point_in_convex(o.footprint(), (s.x, s.y)):
                raise ValueError(f"start: ({s.x}, {s.y}) lies inside obstacles[{i}]")
        return self

    # ------------------------------------------------------------------ derived quantities
    @property
    def source(self) -> Path | None:
        """The YAML file this arena came from, if any."""
        return self._source

    @property
    def where(self) -> str:
        return f"arena file '{self._source}'" if self._source else f"arena '{self.name}'"

    @property
    def substeps(self) -> int:
        """Bullet steps per control step."""
        return int(round(self.control_dt / self.physics_dt))

    @property
    def max_steps(self) -> int:
        """Control steps per episode."""
        return int(round(self.t_max / self.control_dt))

    @property
    def cells(self) -> int:
        return self.grid * self.grid

    @property
    def cell_size(self) -> float:
        return self.size / self.grid

    @cached_property
    def solid_footprints(self) -> tuple[tuple[str, np.ndarray], ...]:
        """(``walls[i]`` / ``obstacles[i]``, floor polygon) for every solid, for overlap checks."""
        out = [(f"walls[{i}]", w.footprint()) for i, w in enumerate(self.walls)]
        out += [(f"obstacles[{i}]", o.footprint()) for i, o in enumerate(self.obstacles)]
        return tuple(out)


def _one_line(err: ValidationError) -> str:
    """The first pydantic error as ``field.path: message`` (list indices as ``[i]``)."""
    e = err.errors()[0]
    parts: list[str] = []
    for item in e["loc"]:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item in ("box", "cylinder", "mesh"):
            continue  # discriminator tag pydantic inserts into the location
        else:
            parts.append(("." if parts else "") + ("from" if item == "from_" else str(item)))
    field = "".join(parts)
    msg = str(e["msg"]).removeprefix("Value error, ")
    msg = msg.replace("\n", " ")
    return f"{field}: {msg}" if field else msg


def _load_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh = trimesh.load(str(path), force="mesh")
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or len(mesh.vertices) < 3:
        raise ValueError("holds no triangles")
    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if not np.isfinite(v).all():
        raise ValueError("has non-finite vertices")
    return v, f


def arena_from_dict(data: Any, source: Path | str | None = None) -> ArenaSpec:
    """Validate a parsed YAML mapping (mesh files resolved against ``source``'s folder).

    Raises:
        ArenaSpecError: one line naming the file and the offending field.
    """
    src = Path(source) if source is not None else None
    where = f"arena file '{src}'" if src is not None else "arena"
    if not isinstance(data, dict):
        raise ArenaSpecError(f"{where}: expected a mapping at the top level, got "
                             f"{type(data).__name__}")
    try:
        spec = ArenaSpec.model_validate(data)
    except ValidationError as exc:
        raise ArenaSpecError(f"{where}: {_one_line(exc)}") from None
    spec._source = src
    base = src.parent if src is not None else Path.cwd()
    half = spec.size / 2 + _EDGE_TOL
    for i, o in enumerate(spec.obstacles):
        if o.type != "mesh":
            continue
        path = (base / o.file).resolve()
        if not path.is_file():
            raise ArenaSpecError(f"{where}: obstacles[{i}].file: no such mesh file '{o.file}' "
                                 f"(looked for {path})")
        try:
            v, f = _load_mesh(path)
        except Exception as exc:  # trimesh raises many types for unreadable files
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ArenaSpecError(f"{where}: obstacles[{i}].file: '{o.file}' is not a readable "
                                 f"triangle mesh ({msg})") from None
        world = o.transform(v)
        if np.abs(world[:, :2]).max() > half:
            raise ArenaSpecError(f"{where}: obstacles[{i}]: mesh '{o.file}' reaches outside the "
                                 f"arena (size {spec.size})")
        o.attach(world, f)
        s = spec.start
        if geometry.point_in_convex(o.footprint(), (s.x, s.y)):
            raise ArenaSpecError(f"{where}: start: ({s.x}, {s.y}) lies inside obstacles[{i}]")
    return spec


def shipped_dir() -> Path:
    """Folder of the arenas shipped inside the package (``gesp_evo/data/arenas``): the one copy
    of each shipped arena, found the same way from a checkout and from an installed package."""
    return Path(str(resources.files("gesp_evo").joinpath("data", "arenas")))


def shipped_arenas() -> list[str]:
    """Names of the arenas shipped with the package (``gesp_evo/data/arenas/*.yaml``)."""
    return sorted(p.stem for p in shipped_dir().glob("*.yaml"))


def resolve_arena_path(name_or_path: str | Path) -> Path:
    """A shipped arena's file from its name (``"obstacles"``), or the given YAML path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists() or len(p.parts) > 1:
        return p
    candidate = shipped_dir() / f"{name_or_path}.yaml"
    if not candidate.is_file():
        raise ArenaSpecError(f"arena: unknown arena {str(name_or_path)!r}; shipped arenas are "
                             f"{', '.join(shipped_arenas())}, or give a path to a YAML file")
    return candidate


def load_arena(name_or_path: str | Path | ArenaSpec) -> ArenaSpec:
    """Load and validate an arena by shipped name or by path to any YAML file.

    Raises:
        ArenaSpecError: one line naming the file and the field.
    """
    if isinstance(name_or_path, ArenaSpec):
        return name_or_path
    path = resolve_arena_path(name_or_path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ArenaSpecError(f"arena file '{path}': cannot read it ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ArenaSpecError(f"arena file '{path}': not UTF-8 text") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).replace("\n", " ")
        raise ArenaSpecError(f"arena file '{path}': not valid YAML ({first})") from None
    spec = arena_from_dict(data, path)
    log.debug("loaded arena %s from %s", spec.name, path)
    return spec
