# Own design: a lattice of pillars and a few turned crates; open, so coverage rewards sweeping.
name: pillars
description: 'Cylinder lattice with turned boxes (own design)'
size: 2.0
grid: 8
t_max: 30.0
control_dt: 0.1
physics_dt: 0.01       # 10 Bullet steps per control step (paper: 0.005; see spec.py)
solver_iterations: 10
floor_friction: 1.0
start: {x: 0.0, y: 0.0, yaw: 0.785398}
walls:
  - {from: [-1, -1], to: [1, -1], thickness: 0.03, height: 0.15}  # outer
  - {from: [1, -1], to: [1, 1], thickness: 0.03, height: 0.15}  # outer
  - {from: [1, 1], to: [-1, 1], thickness: 0.03, height: 0.15}  # outer
  - {from: [-1, 1], to: [-1, -1], thickness: 0.03, height: 0.15}  # outer
  # a short baffle in the north-west
  - {from: [-0.8, 0.45], to: [-0.35, 0.45], thickness: 0.01, height: 0.15}
obstacles:
  - {type: cylinder, position: [-0.5, -0.5], radius: 0.05, height: 0.2}
  - {type: cylinder, position: [-0.5, 0.0], radius: 0.05, height: 0.2}
  - {type: cylinder, position: [-0.5, 0.5], radius: 0.05, height: 0.2}
  - {type: cylinder, position: [0.0, -0.5], radius: 0.05, height: 0.2}
  - {type: cylinder, position: [0.0, 0.5], radius: 0.05, height: 0.2}
  - {type: cylinder, position: [0.5, -0.5], radius: 0.05, height: 0.2}
  - {type: cylinder, position: [0.5, 0.0], radius: 0.05, height: 0.2}
  - {type: cylinder, position: [0.5, 0.5], radius: 0.05, height: 0.2}
  - {type: box, position: [0.75, -0.25], size: [0.16, 0.08, 0.1], yaw: 0.4}
  - {type: box, position: [-0.25, -0.78], size: [0.16, 0.08, 0.1], yaw: -0.7}
  - {type: box, position: [0.25, 0.78], size: [0.16, 0.08, 0.1], yaw: 1.1}
