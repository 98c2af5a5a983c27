# Standard vs GESP (t_grace = 0.2 t_max, as the original ran it) with NIPES on both paper arenas,
# 10 seeds each (the paper ran 30, seeds 2-31). Each run spends 10^6 control steps (100 000 simulated seconds);
# 10-20 CPU-minutes per run (the arena simulates ~850-2000 control steps per second per core),
# so the 40 runs take roughly 3-7 h with --jobs 2.
#   gesp-evo compare configs/suites/arena_stoppers.yaml --jobs 2
name: arena_stoppers
base: ../arena/obstacles_nipes_standard.yaml
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
axes:
  arena:
    obstacles: {task.arena: obstacles}
    hard_race: {task.arena: hard_race}
  stopper:
    standard: {stopper: {type: never}}
    gesp: {stopper: {type: gesp, grace_fraction: 0.2, rule: simple}}
