# Nested morphology evolution, cppn bodies on the paper's rough terrain.
# Outer: (mu + lambda) over body genomes. Inner: a fresh CMA-ES per body learns its
# oscillators (4 per joint), 40 inner evaluations per body.
# GESP (its default rule: docs/stopping.md, Defaults) on every inner evaluation, and GESP on each
# body's learning curve (two-level).
name: nested_cppn_gesp_two_level
seed: 2
task:
  type: modular2d
  terrain: rough_seed4
  t_max: 4800
  reeval_t_max: 10000
  genome: {type: cppn}
learner: {type: mu_lambda, mu: 5, lambda: 10}
stopper: {type: gesp, t_grace: 130}
stopper_sync: 1
nested:
  learner: {type: cmaes, sigma0: 0.5, popsize: 8}
  budget: {evaluations: 40}
  # two-level: halt the learning of a body whose learning curve falls behind the best body's
  body_stopper: {type: gesp, grace_fraction: 0.25}
budget: {steps: 20000000}
reevaluate: {final_episodes: 1}
