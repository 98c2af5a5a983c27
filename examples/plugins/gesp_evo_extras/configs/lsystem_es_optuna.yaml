# Nested 2D creatures with this package's parts: L-System bodies by (mu + lambda) outside, each
# body's oscillators learned by OpenAI-ES inside, GESP on every inner evaluation, and Optuna's
# MedianPruner on each body's learning curve. Installed, the package needs no plugins: list.
name: lsystem_es_optuna
seed: 3
task:
  type: modular2d
  terrain: rough_seed4
  t_max: 300
  reeval_t_max: 300
  genome: {type: lsystem}
learner: {type: mu_lambda, mu: 2, lambda: 4}
# the paper's rule, as this example's figures were measured (GESP's default is the simple
# rule: docs/stopping.md, Defaults)
stopper: {type: gesp, t_grace: 60, rule: paper}
stopper_sync: 1
nested:
  learner: {type: openai_es, popsize: 4, sigma: 0.3}
  budget: {evaluations: 8}
  body_stopper: {type: optuna, pruner: MedianPruner,
                 options: {n_startup_trials: 2, n_warmup_steps: 4}}
budget: {generations: 3}
reevaluate: {final_episodes: 0}
