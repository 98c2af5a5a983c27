# Nested morphology evolution, lsystem bodies on the paper's rough terrain.
# Outer: (mu + lambda) over body genomes. Inner: a fresh CMA-ES per body learns its
# oscillators (4 per joint), 40 inner evaluations per body.
# GESP (its default rule: docs/stopping.md, Defaults) on every inner evaluation, and the
# percentile body stopper on each body's learning curve
# (see below).
name: nested_lsystem_gesp_percentile
seed: 2
task:
  type: modular2d
  terrain: rough_seed4
  t_max: 4800
  reeval_t_max: 10000
  genome: {type: lsystem}
learner: {type: mu_lambda, mu: 5, lambda: 10}
stopper: {type: gesp, t_grace: 130}
stopper_sync: 1
nested:
  learner: {type: cmaes, sigma0: 0.5, popsize: 8}
  budget: {evaluations: 40}
  # the body stopper to try first (docs/nested.md, "Which body stopper"; in 2D at scale GESP
  # alone saved more than GESP with it): halt a body whose best-so-far is below the lower
  # quartile of the earlier bodies' at the same inner evaluation, once 5 bodies finished and
  # after a quarter of the inner budget; audit every 4th halted body, so the report shows the
  # false-stop rate
  body_stopper: {type: percentile, q: 25, startup: 5, warmup: 10}
  audit: {every: 4}
budget: {steps: 20000000}
reevaluate: {final_episodes: 1}
