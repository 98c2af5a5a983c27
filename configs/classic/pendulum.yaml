# Pendulum-v1 with a linear policy learned by CMA-ES (the paper's "classic control" testbed).
# Standard (no early stopping); the suites swap in GESP.
name: pendulum
seed: 0
task:
  type: gym
  env_id: Pendulum-v1
  t_max: 200
  policy: {type: linear}
  random_starts: true
learner:
  type: cmaes
  sigma0: 1.0
  censoring: value_at_stop
stopper: {type: never}
budget:
  steps: 200000
reevaluate:
  final_episodes: 10
