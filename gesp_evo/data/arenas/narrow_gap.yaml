# Own design, for body evolution: two rooms joined by a 15 cm gap in the dividing wall. The
# robot starts in the west room (32 of the 64 cells); only a body narrower than the gap (wheels
# included: a wheeled chassis under about 12 cm wide) can reach the east room, so coverage
# beyond 32 cells rewards a change of body, not only a better controller. The default robot
# (17.6 cm across its wheels) cannot pass.
name: narrow_gap
description: 'Two rooms joined by a 15 cm gap (own design; rewards narrow bodies)'
size: 2.0
grid: 8
t_max: 30.0
control_dt: 0.1
physics_dt: 0.01       # 10 Bullet steps per control step (paper: 0.005; see spec.py)
solver_iterations: 10
floor_friction: 1.0
start: {x: -0.5, y: 0.0, yaw: 0.0}
walls:
  - {from: [-1, -1], to: [1, -1], thickness: 0.03, height: 0.15}  # outer
  - {from: [1, -1], to: [1, 1], thickness: 0.03, height: 0.15}  # outer
  - {from: [1, 1], to: [-1, 1], thickness: 0.03, height: 0.15}  # outer
  - {from: [-1, 1], to: [-1, -1], thickness: 0.03, height: 0.15}  # outer
  # the dividing wall on x = 0, open between y = 0.325 and y = 0.475
  - {from: [0, -1], to: [0, 0.325], thickness: 0.01, height: 0.15}
  - {from: [0, 0.475], to: [0, 1], thickness: 0.01, height: 0.15}
