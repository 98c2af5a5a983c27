# The paper's mujoco testbed: Standard vs GESP (t_grace = 0.2 t_max), CMA-ES on a linear policy,
# 5 seeds each. Ant, hopper and walker2d run with their own problem-specific stopper (the episode
# ends when the agent is unhealthy) and without it (the paper's "without stopping when
# unhealthy" runs). Needs the mujoco extra: pip install -e ".[mujoco]". Hours on 2 cores;
# benchmarks/mujoco_gesp.py runs the same grid at a smaller budget.
name: mujoco_stoppers
base: ../mujoco/hopper.yaml
seeds: [0, 1, 2, 3, 4]
axes:
  task:
    half_cheetah:
      task: {type: gym, env_id: HalfCheetah-v5, t_max: 1000, policy: {type: linear}}
    inverted_double_pendulum:
      task: {type: gym, env_id: InvertedDoublePendulum-v5, t_max: 1000, policy: {type: linear}}
    swimmer:
      task: {type: gym, env_id: Swimmer-v5, t_max: 1000, policy: {type: linear}}
    ant:
      task: {type: gym, env_id: Ant-v5, t_max: 1000, policy: {type: linear},
             env_kwargs: {include_cfrc_ext_in_observation: false, terminate_when_unhealthy: true}}
    hopper: {}
    walker2d:
      task: {type: gym, env_id: Walker2d-v5, t_max: 1000, policy: {type: linear},
             env_kwargs: {terminate_when_unhealthy: true}}
    ant_no_unhealthy_stop:
      task: {type: gym, env_id: Ant-v5, t_max: 1000, policy: {type: linear},
             env_kwargs: {include_cfrc_ext_in_observation: false, terminate_when_unhealthy: false}}
    hopper_no_unhealthy_stop:
      task.env_kwargs.terminate_when_unhealthy: false
    walker2d_no_unhealthy_stop:
      task: {type: gym, env_id: Walker2d-v5, t_max: 1000, policy: {type: linear},
             env_kwargs: {terminate_when_unhealthy: false}}
  stopper:
    standard: {stopper: {type: never}}
    gesp: {stopper: {type: gesp, grace_fraction: 0.2, rule: paper}}
