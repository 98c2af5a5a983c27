# Recovered from the original scene shapes_exploration.ttt (segments: tests/data/arena_walls.json;
# docs/arena.md). Outer walls: centreline on the square's edge, 3 cm thick, so their inner
# faces sit at +-0.985 m as in the scene (1 mm there); the extra thickness lies outside the
# arena and keeps Bullet from tunnelling through.
# Start (0, 0) on a cell corner (cell (4, 4)); the model's yaw is unknown, 0 chosen.
name: obstacles
description: 'ExploreObstacles (shapes_exploration.ttt): six hollow shapes'
size: 2.0
grid: 8
t_max: 30.0
control_dt: 0.1
physics_dt: 0.01       # 10 Bullet steps per control step (paper: 0.005; see spec.py)
solver_iterations: 10
floor_friction: 1.0
start: {x: 0.0, y: 0.0, yaw: 0.000000}
walls:
  - {from: [-1, -1], to: [1, -1], thickness: 0.03, height: 0.15}  # outer
  - {from: [1, -1], to: [1, 1], thickness: 0.03, height: 0.15}  # outer
  - {from: [1, 1], to: [-1, 1], thickness: 0.03, height: 0.15}  # outer
  - {from: [-1, 1], to: [-1, -1], thickness: 0.03, height: 0.15}  # outer
  # square3
  - {from: [0.625, 0.075], to: [0.625, -0.175], thickness: 0.003, height: 0.15}
  - {from: [0.375, 0.075], to: [0.625, 0.075], thickness: 0.003, height: 0.15}
  - {from: [0.375, -0.175], to: [0.375, 0.075], thickness: 0.003, height: 0.15}
  - {from: [0.375, -0.175], to: [0.625, -0.175], thickness: 0.003, height: 0.15}
  # triangle
  - {from: [0.225, -0.475], to: [0.475, -0.475], thickness: 0.003, height: 0.15}
  - {from: [0.724, -0.476], to: [0.476, -0.724], thickness: 0.003, height: 0.15}
  - {from: [0.474, -0.724], to: [0.226, -0.476], thickness: 0.003, height: 0.15}
  - {from: [0.475, -0.475], to: [0.725, -0.475], thickness: 0.003, height: 0.15}
  # square
  - {from: [-0.623, -0.529], to: [-0.421, -0.676], thickness: 0.003, height: 0.15}
  - {from: [-0.623, -0.529], to: [-0.476, -0.327], thickness: 0.003, height: 0.15}
  - {from: [-0.476, -0.327], to: [-0.274, -0.473], thickness: 0.003, height: 0.15}
  - {from: [-0.274, -0.474], to: [-0.421, -0.676], thickness: 0.003, height: 0.15}
  # square1
  - {from: [-0.076, 0.723], to: [0.126, 0.577], thickness: 0.003, height: 0.15}
  - {from: [-0.223, 0.521], to: [-0.076, 0.723], thickness: 0.003, height: 0.15}
  - {from: [-0.223, 0.521], to: [-0.021, 0.374], thickness: 0.003, height: 0.15}
  - {from: [0.126, 0.576], to: [-0.021, 0.374], thickness: 0.003, height: 0.15}
  # triangle1
  - {from: [-0.678, 0.425], to: [-0.475, 0.278], thickness: 0.003, height: 0.15}
  - {from: [-0.623, 0.077], to: [-0.677, 0.423], thickness: 0.003, height: 0.15}
  - {from: [-0.275, 0.13], to: [-0.62, 0.076], thickness: 0.003, height: 0.15}
  - {from: [-0.475, 0.278], to: [-0.273, 0.131], thickness: 0.003, height: 0.15}
  # square2
  - {from: [0.475, 0.725], to: [0.725, 0.725], thickness: 0.003, height: 0.15}
  - {from: [0.475, 0.475], to: [0.475, 0.725], thickness: 0.003, height: 0.15}
  - {from: [0.475, 0.475], to: [0.725, 0.475], thickness: 0.003, height: 0.15}
  - {from: [0.725, 0.725], to: [0.725, 0.475], thickness: 0.003, height: 0.15}
obstacles:
  # 0.02 x 0.02 x 0.05 m posts at the wall ends (recovered scene)
  - {type: box, position: [-0.623, -0.529], size: [0.02, 0.02, 0.05]}  # square
  - {type: box, position: [-0.476, -0.327], size: [0.02, 0.02, 0.05]}  # square
  - {type: box, position: [-0.421, -0.676], size: [0.02, 0.02, 0.05]}  # square
  - {type: box, position: [-0.274, -0.474], size: [0.02, 0.02, 0.05]}  # square
  - {type: box, position: [-0.274, -0.473], size: [0.02, 0.02, 0.05]}  # square
  - {type: box, position: [-0.223, 0.521], size: [0.02, 0.02, 0.05]}  # square1
  - {type: box, position: [-0.076, 0.723], size: [0.02, 0.02, 0.05]}  # square1
  - {type: box, position: [-0.021, 0.374], size: [0.02, 0.02, 0.05]}  # square1
  - {type: box, position: [0.126, 0.576], size: [0.02, 0.02, 0.05]}  # square1
  - {type: box, position: [0.126, 0.577], size: [0.02, 0.02, 0.05]}  # square1
  - {type: box, position: [0.475, 0.475], size: [0.02, 0.02, 0.05]}  # square2
  - {type: box, position: [0.475, 0.725], size: [0.02, 0.02, 0.05]}  # square2
  - {type: box, position: [0.725, 0.475], size: [0.02, 0.02, 0.05]}  # square2
  - {type: box, position: [0.725, 0.725], size: [0.02, 0.02, 0.05]}  # square2
  - {type: box, position: [0.375, -0.175], size: [0.02, 0.02, 0.05]}  # square3
  - {type: box, position: [0.375, 0.075], size: [0.02, 0.02, 0.05]}  # square3
  - {type: box, position: [0.625, -0.175], size: [0.02, 0.02, 0.05]}  # square3
  - {type: box, position: [0.625, 0.075], size: [0.02, 0.02, 0.05]}  # square3
  - {type: box, position: [0.225, -0.475], size: [0.02, 0.02, 0.05]}  # triangle
  - {type: box, position: [0.475, -0.725], size: [0.02, 0.02, 0.05]}  # triangle
  - {type: box, position: [0.475, -0.475], size: [0.02, 0.02, 0.05]}  # triangle
  - {type: box, position: [0.725, -0.475], size: [0.02, 0.02, 0.05]}  # triangle
  - {type: box, position: [-0.678, 0.425], size: [0.02, 0.02, 0.05]}  # triangle1
  - {type: box, position: [-0.622, 0.075], size: [0.02, 0.02, 0.05]}  # triangle1
  - {type: box, position: [-0.475, 0.278], size: [0.02, 0.02, 0.05]}  # triangle1
  - {type: box, position: [-0.273, 0.131], size: [0.02, 0.02, 0.05]}  # triangle1
