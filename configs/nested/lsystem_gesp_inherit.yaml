# Nested morphology evolution, lsystem bodies on the paper's rough terrain: lsystem_gesp.yaml
# with each child body's first controller its parent's best (init: inherit), so its inner
# learning starts from a gait. The 2D setting that saved the most in the grid at scale (this
# episode length, with a smaller population and budget than here: docs/benchmarks.md).
# Outer: (mu + lambda) over body genomes. Inner: a fresh CMA-ES per body learns its oscillators
# (4 per joint), 40 inner evaluations per body. GESP (its default rule: docs/stopping.md,
# Defaults) on every inner evaluation (t_grace = 130 frames), a fresh reference per body.
# The evidence, and what inheritance alone gives: docs/benchmarks.md, "Stoppers at scale".
name: nested_lsystem_gesp_inherit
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
  init: inherit
budget: {steps: 20000000}
reevaluate: {final_episodes: 1}
