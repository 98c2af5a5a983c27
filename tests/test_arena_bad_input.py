"""Bad arena files: each mistake is one clear line naming the file and the field, and nothing
is left half-built (no leaked PyBullet connection)."""

from __future__ import annotations

from pathlib import Path

import pybullet
import pytest
import yaml

from gesp_evo.environments.arena import env as env_module
from gesp_evo.environments.arena.env import ExploreArenaEnv
from gesp_evo.environments.arena.spec import load_arena
from gesp_evo.errors import ArenaSpecError

OUTER = [
    {"from": [-1.0, -1.0], "to": [1.0, -1.0], "thickness": 0.03},
    {"from": [1.0, -1.0], "to": [1.0, 1.0], "thickness": 0.03},
]


def connections() -> int:
    return sum(pybullet.getConnectionInfo(physicsClientId=i)["isConnected"] for i in range(64))


def write(tmp_path: Path, data: dict, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def error_of(path: Path) -> str:
    before = connections()
    with pytest.raises(ArenaSpecError) as info:
        ExploreArenaEnv(path)
    assert connections() == before, "a failed build leaked a PyBullet connection"
    msg = str(info.value)
    assert "\n" not in msg
    assert str(path) in msg
    return msg


def test_wall_outside_size(tmp_path):
    msg = error_of(write(tmp_path, {"size": 2.0, "walls": [*OUTER, {"from": [0, 0],
                                                                    "to": [1.5, 0.2]}]}))
    assert "walls[2].to: " in msg and "outside" in msg


def test_start_inside_wall(tmp_path):
    wall = {"from": [0.3, -0.5], "to": [0.3, 0.5], "thickness": 0.05}
    msg = error_of(write(tmp_path, {"walls": [wall], "start": {"x": 0.3, "y": 0.0}}))
    assert "start: " in msg and "walls[0]" in msg


def test_start_footprint_overlaps_wall(tmp_path):
    """The start point is clear but the robot's footprint is not."""
    wall = {"from": [0.05, -0.5], "to": [0.05, 0.5]}
    msg = error_of(write(tmp_path, {"walls": [wall], "start": {"x": 0.0, "y": 0.0}}))
    assert "start" in msg and "footprint" in msg and "walls[0]" in msg


def test_start_inside_obstacle(tmp_path):
    box = {"type": "box", "position": [0.5, 0.5], "size": [0.3, 0.3, 0.1]}
    msg = error_of(write(tmp_path, {"obstacles": [box], "start": {"x": 0.5, "y": 0.5}}))
    assert "start" in msg and "obstacles[0]" in msg


def test_missing_mesh(tmp_path):
    mesh = {"type": "mesh", "file": "meshes/nowhere.obj", "position": [0.5, 0.5]}
    msg = error_of(write(tmp_path, {"obstacles": [mesh]}))
    assert "obstacles[0].file" in msg and "no such mesh file" in msg and "nowhere.obj" in msg


@pytest.mark.parametrize("name,content", [
    ("junk.obj", "this is not a mesh\n"),
    ("junk.stl", "\x00\x01 definitely not an STL"),
    ("junk.xyz", "1 2 3\n"),
])
def test_not_a_mesh(tmp_path, name, content):
    (tmp_path / name).write_text(content)
    mesh = {"type": "mesh", "file": name, "position": [0.5, 0.5]}
    msg = error_of(write(tmp_path, {"obstacles": [mesh]}))
    assert "obstacles[0].file" in msg and "not a readable triangle mesh" in msg


@pytest.mark.parametrize("field,value", [("size", 0), ("size", -2.0), ("grid", 0),
                                         ("grid", -3), ("grid", 2.5), ("t_max", 0)])
def test_non_positive(tmp_path, field, value):
    msg = error_of(write(tmp_path, {field: value}))
    assert msg.split(": ")[1] == field


def test_unknown_field_and_typo(tmp_path):
    msg = error_of(write(tmp_path, {"walls": [{"from": [0, 0], "to": [0.5, 0], "colour": 1}]}))
    assert "walls[0].colour" in msg and "Extra inputs" in msg
    msg = error_of(write(tmp_path, {"sise": 2.0}))
    assert "sise" in msg
    msg = error_of(write(tmp_path, {"obstacles": [{"type": "cone", "position": [0, 0]}]}))
    assert "obstacles[0]" in msg


def test_physics_dt_must_divide_control_dt(tmp_path):
    msg = error_of(write(tmp_path, {"physics_dt": 0.03}))
    assert "control_dt" in msg and "physics_dt" in msg


def test_not_yaml_and_unknown_name(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("size: [1, 2\n")
    with pytest.raises(ArenaSpecError, match="not valid YAML"):
        load_arena(path)
    with pytest.raises(ArenaSpecError, match="unknown arena 'nosuch'.*obstacles"):
        load_arena("nosuch")
    with pytest.raises(ArenaSpecError, match="cannot read"):
        load_arena(tmp_path / "missing.yaml")


def test_failure_after_connect_disconnects(monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("simulated build failure")

    monkeypatch.setattr(env_module, "build_world", boom)
    before = connections()
    with pytest.raises(RuntimeError, match="simulated"):
        ExploreArenaEnv("obstacles")
    assert connections() == before
