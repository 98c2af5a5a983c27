"""Robot specs: the default substitute robot, dict round trip, and a two-wheel caster design."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gesp_evo.environments  # noqa: F401  (registers the envs)
from gesp_evo.environments.arena.robot import RobotSpec, WheelSpec


def test_default_robot_is_the_documented_substitute():
    r = RobotSpec.default()
    assert r.n_wheels == 4 and r.n_sensors == 2
    assert r.chassis_size == (0.20, 0.15, 0.06)
    assert 0.3 <= r.chassis_mass + sum(w.mass for w in r.wheels) <= 0.5
    assert {w.radius for w in r.wheels} == {0.03}
    assert {(w.max_speed, w.max_torque) for w in r.wheels} == {(10.0, 0.183)}
    assert {s.range for s in r.sensors} == {1.0}
    assert r.ride_height == pytest.approx(0.04)


def test_dict_round_trip_and_gym_make_with_dict():
    r = RobotSpec.default()
    assert RobotSpec.from_dict(r.to_dict()) == r
    env = gym.make("gesp_evo/ExploreArena-v0", arena="obstacles", robot=r.to_dict())
    try:
        assert env.unwrapped.robot_spec == r
    finally:
        env.close()


def test_two_wheels_and_caster_drive_straight():
    r = RobotSpec(wheels=(WheelSpec(position=(0.03, 0.083, -0.01)),
                          WheelSpec(position=(0.03, -0.083, -0.01))), caster=True)
    env = gym.make("gesp_evo/ExploreArena-v0", arena="pillars", robot=r, t_max=2.0)
    try:
        assert env.action_space.shape == (2,)
        env.reset()
        x0, y0, yaw0 = env.unwrapped.robot_pose()
        for _ in range(10):
            *_, info = env.step(np.ones(2, dtype=np.float32))
        x, y, yaw = env.unwrapped.robot_pose()
        dist = np.hypot(x - x0, y - y0)
        assert 0.15 < dist < 0.35  # about 0.3 m/s for 1 s
        assert abs(yaw - yaw0) < 0.1 and abs(info["z"] - r.ride_height) < 0.01
    finally:
        env.close()


@pytest.mark.parametrize("kw,field", [({"chassis_mass": 0}, "chassis_mass"),
                                      ({"wheels": ()}, "wheels"),
                                      ({"chassis_size": (0.2, -1, 0.1)}, "chassis_size[1]")])
def test_bad_robot(kw, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[")):
        RobotSpec(**kw)
