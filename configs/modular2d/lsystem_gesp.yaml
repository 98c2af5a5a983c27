# 2D modular creatures, lsystem encoding, on the paper's rough terrain (seed 4), with GESP as the
# evidence recommends (docs/stopping.md, Defaults): the simple rule f[t] < ref[t - 130] (GESP's
# default rule), Modification 1 on (stopped robots are never the best), t_grace = 130 frames as in
# the paper. lsystem_gesp_paper.yaml is the replication config with the paper's max/min rule.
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
