# Own design: a 3 m arena with a 12 x 12 grid and boulders given as a triangle mesh
# (meshes/boulder.obj: a convex low-poly rock, vertical sides up to 7 cm then a bevelled top,
# made with trimesh from a seeded Generator), plus a wall spur and a cylinder.
name: boulders
description: 'Mesh boulders in a larger arena (own design)'
size: 3.0
grid: 12
t_max: 30.0
control_dt: 0.1
physics_dt: 0.01       # 10 Bullet steps per control step (paper: 0.005; see spec.py)
solver_iterations: 10
floor_friction: 1.0
start: {x: -1.1, y: -1.1, yaw: 0.785398}
walls:
  - {from: [-1.5, -1.5], to: [1.5, -1.5], thickness: 0.03, height: 0.15}  # outer
  - {from: [1.5, -1.5], to: [1.5, 1.5], thickness: 0.03, height: 0.15}  # outer
  - {from: [1.5, 1.5], to: [-1.5, 1.5], thickness: 0.03, height: 0.15}  # outer
  - {from: [-1.5, 1.5], to: [-1.5, -1.5], thickness: 0.03, height: 0.15}  # outer
  - {from: [0.0, -1.5], to: [0.0, -0.6], thickness: 0.02, height: 0.15}  # spur
obstacles:
  - {type: mesh, file: meshes/boulder.obj, position: [-0.6, 0.5], yaw: 0.0, scale: 1.0}
  - {type: mesh, file: meshes/boulder.obj, position: [0.6, 0.6], yaw: 1.3, scale: 1.4}
  - {type: mesh, file: meshes/boulder.obj, position: [0.8, -0.7], yaw: 2.1, scale: 1.2}
  - {type: mesh, file: meshes/boulder.obj, position: [-0.4, -0.5], yaw: 0.6, scale: 0.8}
  - {type: mesh, file: meshes/boulder.obj, position: [0.1, 1.0], yaw: 2.9, scale: 1.0}
  - {type: mesh, file: meshes/boulder.obj, position: [-1.0, 1.0], yaw: 4.0, scale: 1.5}
  - {type: cylinder, position: [1.0, 0.0], radius: 0.08, height: 0.2}
