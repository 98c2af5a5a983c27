# Nested morphology evolution, lsystem bodies on the paper's rough terrain:
# lsystem_gesp_inherit.yaml with its inner GESP under a 5 % risk budget, for a study that needs
# each body's own best controller (that config's fixed grace stops many inner evaluations that
# would have become their body's best).
# The grace is not fixed: every 5th inner stop is audited (run on to its end, outside the
# budget), and between outer generations the grace moves along its ladder toward the shortest
# whose audited false-stop rate is within 5 % (docs/stopping.md, "Risk budget"), on the paper's
# rule (the rule a budget runs when its config names none). The walk starts at 0.5 t_max (a
# budget's default start, written out), not at GESP's everyday 0.2: with inheritance, in 2D, a
# walk from 0.2 broke the budget and one from 0.5 came out at it (its interval holding 5 %),
# saving less (docs/benchmarks.md, "What the grid at scale says").
name: nested_lsystem_gesp_inherit_risk
seed: 2
task:
  type: modular2d
  terrain: rough_seed4
  t_max: 4800
  reeval_t_max: 10000
  genome: {type: lsystem}
learner: {type: mu_lambda, mu: 5, lambda: 10}
stopper: {type: gesp, risk: 0.05, grace_fraction: 0.5}
stopper_sync: 1
nested:
  learner: {type: cmaes, sigma0: 0.5, popsize: 8}
  budget: {evaluations: 40}
  init: inherit
  inner_audit: {every: 5}
budget: {steps: 20000000}
reevaluate: {final_episodes: 1}
