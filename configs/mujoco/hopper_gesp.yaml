# Hopper-v5, linear policy learned by CMA-ES (the paper's mujoco testbed).
# Stopper: GESP, t_grace = 0.2 t_max as in the paper.
# The task's own problem-specific stopper is on: the episode ends when the agent is
# unhealthy (gymnasium's terminate_when_unhealthy, recorded as outcome 'terminated').
name: hopper_gesp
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
# the paper's rule, as the paper ran this task (a replication config; GESP's default is the
# simple rule: docs/stopping.md, Defaults)
stopper: {type: gesp, grace_fraction: 0.2, rule: paper}
budget:
  steps: 1000000
reevaluate:
  final_episodes: 5
