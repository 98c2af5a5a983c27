# A flat start pad, then a staircase of 20 treads 1 m long rising 0.1 m each, then a flat tail.
kind: steps
height: 5.0
pad: 10.0
step_length: 1.0
step_height: 0.1
n_steps: 20
tail: 5.0
friction: 2.5
