"""Distance sensors: readings against a wall at known distances, and 0 beyond range."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from gesp_evo.environments.arena.env import ExploreArenaEnv
from gesp_evo.environments.arena.robot import RobotSpec

WALL_X, WALL_T = 1.0, 0.02


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    """A 3 m arena holding a single long wall whose face is at x = WALL_X - WALL_T / 2."""
    path = tmp_path_factory.mktemp("arena") / "one_wall.yaml"
    path.write_text(yaml.safe_dump({
        "name": "one_wall", "size": 3.0, "grid": 6,
        "walls": [{"from": [WALL_X, -1.4], "to": [WALL_X, 1.4], "thickness": WALL_T,
                   "height": 0.15}],
    }))
    e = ExploreArenaEnv(path)
    yield e
    e.close()


def expected(robot: RobotSpec, x0: float, yaw0: float) -> np.ndarray:
    """Nearest hit over each sensor's fan of rays, computed by hand from the sensor layout."""
    face = WALL_X - WALL_T / 2
    out = []
    for s in robot.sensors:
        sx = x0 + math.cos(yaw0) * s.position[0] - math.sin(yaw0) * s.position[1]
        angles = yaw0 + s.yaw + np.linspace(-s.opening / 2, s.opening / 2, s.rays)
        d = [(face - sx) / math.cos(a) for a in angles if math.cos(a) > 0]
        d = [v for v in d if 0 <= v <= s.range]
        out.append(min(d) if d else 0.0)
    return np.array(out)


@pytest.mark.parametrize("gap", [0.05, 0.2, 0.5, 0.8])
def test_reading_facing_wall(env, gap):
    robot = env.robot_spec
    x0 = WALL_X - WALL_T / 2 - gap - robot.sensors[0].position[0]
    obs, _ = env.reset(options={"start": (x0, 0.0, 0.0)})
    want = expected(robot, x0, 0.0)
    # the nearest ray is 6.25 degrees off the wall normal: distance = gap / cos(6.25 deg)
    assert want[0] == pytest.approx(gap / math.cos(math.radians(12.5) - 0.109), rel=1e-6)
    np.testing.assert_allclose(obs, want, atol=2e-4)
    assert obs[0] == pytest.approx(obs[1], abs=1e-5)  # symmetric sensors, symmetric view


def test_reading_turned_robot(env):
    robot = env.robot_spec
    yaw = math.radians(20)
    x0 = 0.4
    obs, _ = env.reset(options={"start": (x0, 0.0, yaw)})
    want = expected(robot, x0, yaw)
    np.testing.assert_allclose(obs, want, atol=2e-4)
    assert obs[1] < obs[0]  # the right sensor now looks straighter at the wall


def test_zero_beyond_range(env):
    x0 = WALL_X - WALL_T / 2 - 1.05 - env.robot_spec.sensors[0].position[0]
    obs, _ = env.reset(options={"start": (x0, 0.0, 0.0)})
    np.testing.assert_array_equal(obs, [0.0, 0.0])
    # facing away from the only wall: nothing at all in range
    obs, _ = env.reset(options={"start": (0.5, 0.0, math.pi)})
    np.testing.assert_array_equal(obs, [0.0, 0.0])


def test_readings_follow_motion(env):
    """Driving at the wall shortens the readings step after step."""
    obs, _ = env.reset(options={"start": (0.0, 0.0, 0.0)})
    last = obs[0]
    for _ in range(5):
        obs, *_ = env.step(np.ones(4))
        assert 0 < obs[0] < last
        last = obs[0]
