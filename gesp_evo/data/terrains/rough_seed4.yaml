# The paper's terrain (docs/modular2d.md, "Terrain"): gym 0.18 seeding with seed 4, 200 points 14/30 m apart,
# flat start pad up to x = 9.33, roughness growing with x, ground ending at x = 92.87.
kind: rough
seed: 4
n_points: 200
step: 0.4666666666666667
height: 5.0
startpad: 20
grass: 10
max_perturbance: 24
friction: 2.5
