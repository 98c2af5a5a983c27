# Recovered from the original scene hard_race.ttt (segments: tests/data/arena_walls.json;
# docs/arena.md). Outer walls: centreline on the square's edge, 3 cm thick, so their inner
# faces sit at +-0.985 m as in the scene (1 mm there); the extra thickness lies outside the
# arena and keeps Bullet from tunnelling through.
# Start (-0.75, -0.85) in the left corridor, facing up it (+y); the model's yaw is unknown.
name: hard_race
description: 'ExploreHardRace (hard_race.ttt): race track of R, A, P walls'
size: 2.0
grid: 8
t_max: 30.0
control_dt: 0.1
physics_dt: 0.01       # 10 Bullet steps per control step (paper: 0.005; see spec.py)
solver_iterations: 10
floor_friction: 1.0
start: {x: -0.75, y: -0.85, yaw: 1.570796}
walls:
  - {from: [-1, -1], to: [1, -1], thickness: 0.03, height: 0.15}  # outer
  - {from: [1, -1], to: [1, 1], thickness: 0.03, height: 0.15}  # outer
  - {from: [1, 1], to: [-1, 1], thickness: 0.03, height: 0.15}  # outer
  - {from: [-1, 1], to: [-1, -1], thickness: 0.03, height: 0.15}  # outer
  # R_walls
  - {from: [-0.525, -0.975], to: [-0.525, -0.725], thickness: 0.003, height: 0.15}
  - {from: [-0.026, -0.974], to: [-0.274, -0.726], thickness: 0.003, height: 0.15}
  - {from: [-0.524, 0.524], to: [-0.276, 0.276], thickness: 0.003, height: 0.15}
  - {from: [-0.525, 0.275], to: [-0.525, 0.525], thickness: 0.003, height: 0.15}
  - {from: [-0.525, 0.025], to: [-0.525, 0.275], thickness: 0.003, height: 0.15}
  - {from: [-0.274, 0.274], to: [-0.026, 0.026], thickness: 0.003, height: 0.15}
  - {from: [-0.525, -0.225], to: [-0.525, 0.025], thickness: 0.003, height: 0.15}
  - {from: [-0.026, 0.024], to: [-0.274, -0.224], thickness: 0.003, height: 0.15}
  - {from: [-0.276, -0.226], to: [-0.524, -0.474], thickness: 0.003, height: 0.15}
  - {from: [-0.525, -0.475], to: [-0.525, -0.225], thickness: 0.003, height: 0.15}
  - {from: [-0.525, -0.725], to: [-0.525, -0.475], thickness: 0.003, height: 0.15}
  - {from: [-0.276, -0.724], to: [-0.524, -0.476], thickness: 0.003, height: 0.15}
  # A_walls
  - {from: [0.524, 0.974], to: [0.276, 0.726], thickness: 0.003, height: 0.15}
  - {from: [-0.474, 0.974], to: [-0.226, 0.726], thickness: 0.003, height: 0.15}
  - {from: [-0.224, 0.724], to: [0.024, 0.476], thickness: 0.003, height: 0.15}
  - {from: [0.274, 0.724], to: [0.026, 0.476], thickness: 0.003, height: 0.15}
  # P_walls
  - {from: [0.275, -0.525], to: [0.525, -0.525], thickness: 0.003, height: 0.15}
  - {from: [0.525, 0.725], to: [0.525, 0.975], thickness: 0.003, height: 0.15}
  - {from: [0.525, 0.475], to: [0.525, 0.725], thickness: 0.003, height: 0.15}
  - {from: [0.525, 0.225], to: [0.525, 0.475], thickness: 0.003, height: 0.15}
  - {from: [0.525, -0.025], to: [0.525, 0.225], thickness: 0.003, height: 0.15}
  - {from: [0.525, -0.275], to: [0.525, -0.025], thickness: 0.003, height: 0.15}
  - {from: [0.525, -0.525], to: [0.525, -0.275], thickness: 0.003, height: 0.15}
  - {from: [0.524, -0.026], to: [0.276, -0.274], thickness: 0.003, height: 0.15}
  - {from: [0.274, -0.276], to: [0.026, -0.524], thickness: 0.003, height: 0.15}
  - {from: [0.025, -0.525], to: [0.275, -0.525], thickness: 0.003, height: 0.15}
obstacles:
  # 0.02 x 0.02 x 0.05 m posts at the wall ends (recovered scene)
  - {type: box, position: [-0.475, 0.975], size: [0.02, 0.02, 0.05]}  # A_walls
  - {type: box, position: [-0.225, 0.725], size: [0.02, 0.02, 0.05]}  # A_walls
  - {type: box, position: [0.025, 0.475], size: [0.02, 0.02, 0.05]}  # A_walls
  - {type: box, position: [0.275, 0.725], size: [0.02, 0.02, 0.05]}  # A_walls
  - {type: box, position: [0.525, 0.975], size: [0.02, 0.02, 0.05]}  # A_walls
  - {type: box, position: [0.025, -0.525], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.275, -0.525], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.275, -0.275], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.525, -0.525], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.525, -0.275], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.525, -0.025], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.525, 0.225], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.525, 0.475], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.525, 0.725], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [0.525, 0.975], size: [0.02, 0.02, 0.05]}  # P_walls
  - {type: box, position: [-0.525, -0.975], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.525, -0.725], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.525, -0.475], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.525, -0.225], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.525, 0.025], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.525, 0.275], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.525, 0.525], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.275, -0.725], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.275, -0.225], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.275, 0.275], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.025, -0.975], size: [0.02, 0.02, 0.05]}  # R_walls
  - {type: box, position: [-0.025, 0.025], size: [0.02, 0.02, 0.05]}  # R_walls
