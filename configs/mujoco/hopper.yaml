# Hopper-v5, linear policy learned by CMA-ES (the paper's mujoco testbed).
# Stopper: Standard (no early stopping).
# The task's own problem-specific stopper is on: the episode ends when the agent is
# unhealthy (gymnasium's terminate_when_unhealthy, recorded as outcome 'terminated').
name: hopper
seed: 0
task:
  type: gym
  env_id: Hopper-v5
  t_max: 1000
  env_kwargs: {terminate_when_unhealthy: true}
  policy: {type: linear}
  random_starts: true
learner:
  type: cmaes
  sigma0: 1.0
  censoring: value_at_stop
stopper: {type: never}
budget:
  steps: 1000000
reevaluate:
  final_episodes: 5
