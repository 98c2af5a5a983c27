# CartPole-v1 with a linear policy learned by CMA-ES. f[t] = t while the pole is up, so GESP can
# never stop anything here (the paper's control case: ratio of evaluations exactly 1).
name: cartpole
seed: 0
task:
  type: gym
  env_id: CartPole-v1
  t_max: 500
  policy: {type: linear}
  random_starts: true
learner:
  type: cmaes
  sigma0: 1.0
  censoring: value_at_stop
stopper: {type: never}
budget:
  steps: 100000
reevaluate:
  final_episodes: 10
