# Nested morphology evolution in the paper's "obstacles" arena: arena_obstacles_gesp.yaml with
# each child body's first controller its parent's best (init: inherit) and its inner GESP under
# a 5 % risk budget, the arena's soonest arm in the grid at scale (a smaller population and
# budgets than here), its audited inner false stops within the budget.
# The grace is not fixed: every 20th inner stop is audited (run on to its end, outside the
# budget), and between outer generations the grace moves along its ladder toward the shortest
# whose audited false-stop rate is within 5 % (docs/stopping.md, "Risk budget"), on the paper's
# rule (a budget's rule when its config names none). The walk starts at 0.5 t_max (a budget's
# default start, written out): here it saved as much as a walk from GESP's everyday 0.2, with
# fewer audited false stops (docs/benchmarks.md, "What the grid at scale says").
# Bodies, learner and budget as in arena_obstacles_gesp.yaml.
name: nested_arena_obstacles_gesp_inherit_risk
seed: 0
task:
  type: arena
  arena: obstacles
  t_max: 300
  controller: elman
  genome: {type: wheeled}
  env_kwargs: {solver_iterations: 50}
learner: {type: mu_lambda, mu: 5, lambda: 10}
stopper: {type: gesp, risk: 0.05, grace_fraction: 0.5}
stopper_sync: 1
nested:
  learner: {type: nipes, sigma0: 1.0, popsize: 10}
  budget: {evaluations: 100}
  init: inherit
  inner_audit: {every: 20}
budget: {steps: 3000000}
reevaluate: {final_episodes: 1}
