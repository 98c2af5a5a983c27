# Pendulum-v1 with GESP, t_grace = 0.2 * t_max, as in the paper.
name: pendulum_gesp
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
# the paper's rule, as the paper ran this task (a replication config; GESP's default is the
# simple rule: docs/stopping.md, Defaults)
stopper: {type: gesp, grace_fraction: 0.2, rule: paper}
budget:
  steps: 200000
reevaluate:
  final_episodes: 10
