# Standard vs GESP (t_grace = 0.2 t_max) on Pendulum-v1 and CartPole-v1, 5 seeds each.
name: classic_stoppers
base: ../classic/pendulum.yaml
seeds: [0, 1, 2, 3, 4]
axes:
  task:
    pendulum: {}
    cartpole:
      task: {type: gym, env_id: CartPole-v1, t_max: 500, policy: {type: linear}}
      budget: {steps: 100000}
  stopper:
    standard: {stopper: {type: never}}
    gesp: {stopper: {type: gesp, grace_fraction: 0.2, rule: paper}}
