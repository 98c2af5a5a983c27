# Nested morphology evolution: the three 2D encodings x {Standard, GESP on inner evaluations,
# GESP + two-level stopping}, at equal total simulated frames (all inner evaluations counted).
# 20 M frames per run is about 100 Standard bodies; expect hours on 2 cores.
name: nested_stoppers
base: ../nested/lsystem_standard.yaml
seeds: [2, 3, 4, 5, 6]
axes:
  encoding:
    lsystem: {task.genome.type: lsystem}
    direct: {task.genome.type: direct}
    cppn: {task.genome.type: cppn}
  stopper:
    standard: {stopper: {type: never}}
    gesp: {stopper: {type: gesp, t_grace: 130}}
    gesp_two_level:
      stopper: {type: gesp, t_grace: 130}
      nested.body_stopper: {type: gesp, grace_fraction: 0.25}
