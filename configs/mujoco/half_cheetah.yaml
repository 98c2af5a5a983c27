# HalfCheetah-v5, linear policy learned by CMA-ES (the paper's mujoco testbed).
# Stopper: Standard (no early stopping).
# The task has no problem-specific stopper.
name: half_cheetah
seed: 0
task:
  type: gym
  env_id: HalfCheetah-v5
  t_max: 1000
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
