# Replication config: GESP as the paper states it (the max/min rule, Modification 1: stopped
# robots are never the best), t_grace = 130 frames, 2D modular creatures, cppn encoding, on the
# paper's rough terrain (seed 4). For a new experiment start from cppn_gesp.yaml instead:
# docs/stopping.md, Defaults, has the measurements that chose its rule.
# The paper's EA: population 100, tournament 4, no crossover, no elitism; each generation's
# best is re-evaluated without stopping for 10000 frames.
name: cppn_gesp_paper
seed: 2
task:
  type: modular2d
  terrain: rough_seed4
  t_max: 4800
  reeval_t_max: 10000
  genome: {type: cppn}
learner: {type: generational, population: 100, tournament: 4}
stopper: {type: gesp, t_grace: 130, rule: paper}
budget: {steps: 2000000}
reevaluate: {each_generation: true}
# update GESP's reference after every evaluation, as the original (sequential) runs did
stopper_sync: 1
