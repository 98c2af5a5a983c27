# Nested morphology evolution in the paper's "obstacles" arena (ExploreObstacles).
# Outer: (mu + lambda) over wheeled bodies (gesp_evo.encodings.wheeled: chassis, 2-6 driven
# wheels, 1-4 distance sensors, a caster where the layout needs one). Inner: a fresh NIPES per
# body, with the arena experiment's parameters (lambda 10, sigma0 1, x0 ~ U[-1,1], novelty ratio
# 1 decreasing by 0.05 per generation, IPOP restarts), learns the body's Elman controller (inputs
# = its sensors + bias, 8 hidden + 8 context units, outputs = its wheels), 100 inner evaluations
# of 30 s (300 steps) per body.
# solver_iterations 50: evolved bodies stand still at rest only with more Bullet solver
# iterations than the arena file's 10 (the velocity-held wheels creep by up to ~5 mm in 2 s at 10).
# GESP on every inner evaluation (t_grace = 0.2 t_max), and the percentile body stopper on each
# body's learning curve (see below).
# Budget: 3 M control steps = 300 000 simulated seconds over all inner evaluations (100 Standard
# bodies); compare arms at equal simulated steps.
name: nested_arena_obstacles_gesp_percentile
seed: 0
task:
  type: arena
  arena: obstacles
  t_max: 300
  controller: elman
  genome: {type: wheeled}
  env_kwargs: {solver_iterations: 50}
learner: {type: mu_lambda, mu: 5, lambda: 10}
stopper: {type: gesp, grace_fraction: 0.2, rule: simple}
stopper_sync: 1
nested:
  learner: {type: nipes, sigma0: 1.0, popsize: 10}
  budget: {evaluations: 100}
  # the body stopper to try first (docs/nested.md, "Which body stopper"; in 2D at scale GESP
  # alone saved more than GESP with it): halt a body whose best-so-far is below the lower
  # quartile of the earlier bodies' at the same inner evaluation, once 5 bodies finished and
  # after a quarter of the inner budget; audit every 4th halted body, so the report shows the
  # false-stop rate
  body_stopper: {type: percentile, q: 25, startup: 5, warmup: 25}
  audit: {every: 4}
budget: {steps: 3000000}
reevaluate: {final_episodes: 1}
