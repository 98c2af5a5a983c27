# Nested morphology evolution in both paper arenas: wheeled bodies, NIPES inside, x {Standard,
# GESP on inner evaluations, GESP + two-level stopping, GESP + controller archive}, at equal total
# simulated steps (all inner evaluations counted). 3 M steps per run is 100 Standard bodies, about
# 20-25 CPU-minutes per Standard run at 50 solver iterations; expect most of a day on 2 cores.
#   gesp-evo compare configs/suites/nested_arena_stoppers.yaml --jobs 2
name: nested_arena_stoppers
base: ../nested/arena_obstacles_standard.yaml
seeds: [0, 1, 2, 3, 4]
axes:
  arena:
    obstacles: {task.arena: obstacles}
    hard_race: {task.arena: hard_race}
  stopper:
    standard: {stopper: {type: never}}
    gesp: {stopper: {type: gesp, grace_fraction: 0.2, rule: simple}}
    gesp_two_level:
      stopper: {type: gesp, grace_fraction: 0.2, rule: simple}
      nested.body_stopper: {type: gesp, grace_fraction: 0.25}
    gesp_archive:
      stopper: {type: gesp, grace_fraction: 0.2, rule: simple}
      nested.init: archive
