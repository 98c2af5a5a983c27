# 2D modular creatures, cppn encoding, on the paper's rough terrain (seed 4).
# Problem-specific: the wall of death, moving +0.04 per frame; robots it catches are killed (eligible).
# The paper's EA: population 100, tournament 4, no crossover, no elitism; each generation's
# best is re-evaluated without stopping for 10000 frames.
name: cppn_problem_specific
seed: 2
task:
  type: modular2d
  terrain: rough_seed4
  t_max: 4800
  reeval_t_max: 10000
  genome: {type: cppn}
learner: {type: generational, population: 100, tournament: 4}
stopper: {type: progress_rate, rate: 0.04}
budget: {steps: 2000000}
reevaluate: {each_generation: true}
# update GESP's reference after every evaluation, as the original (sequential) runs did
stopper_sync: 1
