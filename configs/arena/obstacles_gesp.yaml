# Exploration of the paper's "obstacles" arena: an Elman controller (171 weights) learned by
# CMA-ES, every evaluation under GESP with t_grace = 0.2 * t_max (30 s at 0.1 s steps).
name: arena_obstacles_gesp
seed: 0
task: {type: arena, arena: obstacles, t_max: 300, controller: elman}
learner: {type: cmaes, sigma0: 1.0, popsize: 10}
# the paper's rule, as the paper ran this task (a replication config; GESP's default is the
# simple rule: docs/stopping.md, Defaults)
stopper: {type: gesp, grace_fraction: 0.2, rule: paper}
budget: {steps: 30000}
