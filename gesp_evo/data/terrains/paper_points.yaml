# The paper's terrain read from a points file: terrain_seed4.csv beside this file holds the
# original's points (columns i,x,y).
# Shows how to use any measured or hand-made ground profile: a CSV of x,y points.
kind: points
file: terrain_seed4.csv
friction: 2.5
