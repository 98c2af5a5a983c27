# Hopper-v5, linear policy learned by CMA-ES (the paper's mujoco testbed).
# Stopper: GESP, t_grace = 0.2 t_max as in the paper.
# The task's own stopper is OFF (terminate_when_unhealthy: false): the paper's runs
# "without stopping when unhealthy".
name: hopper_no_unhealthy_stop_gesp
seed: 0
task:
  type: gym
  env_id: Hopper-v5
  t_max: 1000
  env_kwargs: {terminate_when_unhealthy: false}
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
