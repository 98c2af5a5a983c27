# 2D modular creatures, lsystem encoding, on the paper's rough terrain (seed 4).
# GESP, t_grace = 130 frames as in the paper (stopped robots are never the best).
# The paper's EA: population 100, tournament 4, no crossover, no elitism; each generation's
# best is re-evaluated without stopping for 10000 frames.
name: lsystem_gesp
seed: 2
task:
  type: modular2d
  terrain: rough_seed4
  t_max: 4800
  reeval_t_max: 10000
  genome: {type: lsystem}
learner: {type: generational, population: 100, tournament: 4}
stopper: {type: gesp, t_grace: 130}
budget: {steps: 2000000}
reevaluate: {each_generation: true}
# update GESP's reference after every evaluation, as the original (sequential) runs did
stopper_sync: 1
