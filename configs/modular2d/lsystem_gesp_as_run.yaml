# The paper's L-System GESP run as its code actually ran it (docs/modular2d.md), for
# replication next to lsystem_gesp.yaml (the method as the paper states it):
# - the simple rule, stop when f[t] < ref[t - t_grace], not the max/min form;
# - no Modification 1: a stopped evaluation may still become the best and the reference;
# - the original's mutation quirks (x += N(x, sigma) on oscillator genes, leaf-only circles).
# Measured here (4 seeds, 2 M frames): 634 frames per evaluation, against 1151 for
# lsystem_gesp.yaml and the paper's 830; the simple rule accounts for most of the difference.
name: lsystem_gesp_as_run
seed: 2
task:
  type: modular2d
  terrain: rough_seed4
  t_max: 4800
  reeval_t_max: 10000
  genome: {type: lsystem, params: {original_quirks: true}}
learner: {type: generational, population: 100, tournament: 4}
stopper: {type: gesp, t_grace: 130, rule: simple, require_eligible: false}
budget: {steps: 2000000}
reevaluate: {each_generation: true}
stopper_sync: 1
