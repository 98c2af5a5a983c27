# A level floor at the paper's base height (y = 5), as long as the paper's rough terrain.
# The robot spawns at (5, 7) and falls about 1.5 m onto it.
kind: flat
height: 5.0
length: 92.86666666666666
friction: 2.5
