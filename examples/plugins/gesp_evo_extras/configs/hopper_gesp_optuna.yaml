# Evolvable MuJoCo Hopper bodies (limb lengths and widths) by (mu + lambda) outside; each body's
# linear policy learned by CMA-ES inside, GESP on every inner evaluation, Optuna's MedianPruner
# on each body's learning curve. Needs the mujoco extra.
name: hopper_gesp_optuna
seed: 0
task: {type: walker, model: hopper, t_max: 200}
learner: {type: mu_lambda, mu: 2, lambda: 4}
# the paper's rule, as this example's figures were measured (GESP's default is the simple
# rule: docs/stopping.md, Defaults)
stopper: {type: gesp, grace_fraction: 0.2, rule: paper}
stopper_sync: 1
nested:
  learner: {type: cmaes, sigma0: 0.5, popsize: 6}
  budget: {evaluations: 12}
  body_stopper: {type: optuna, pruner: MedianPruner,
                 options: {n_startup_trials: 2, n_warmup_steps: 6}}
budget: {generations: 3}
reevaluate: {final_episodes: 1}
