# The t_grace sweep (the paper's "performance with respect to t_grace" experiment): GESP with
# t_grace = 0, 0.05, 0.2, 0.5 and 1.0 times t_max (1.0 never stops: Standard) on Pendulum,
# CartPole and the L-System creatures, 10 seeds each (the paper ran 30). Compare by t_grace:
#   gesp-evo compare configs/suites/tgrace_sweep.yaml --compare tgrace --jobs 2
# The report's box plots (final_boxplots.png) are the paper's figure: final best objective per
# t_grace value and task. Cost: the classic tasks take minutes; the L-System rows (1 M frames a
# run, 50 runs) take several hours on 2 cores. Cut them with --set, or drop the axis entry.
name: tgrace_sweep
base: ../classic/pendulum.yaml
seeds: [2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
axes:
  task:
    pendulum: {}
    cartpole:
      task: {type: gym, env_id: CartPole-v1, t_max: 500, policy: {type: linear}}
      budget: {steps: 100000}
    lsystem:
      task: {type: modular2d, terrain: rough_seed4, t_max: 4800, reeval_t_max: 10000,
             genome: {type: lsystem}}
      learner: {type: generational, population: 100, tournament: 4}
      budget: {steps: 1000000}
      reevaluate: {each_generation: true}
      stopper_sync: 1
  tgrace:
    t0: {stopper: {type: gesp, grace_fraction: 0.0, rule: paper}}
    t0.05: {stopper: {type: gesp, grace_fraction: 0.05, rule: paper}}
    t0.2: {stopper: {type: gesp, grace_fraction: 0.2, rule: paper}}
    t0.5: {stopper: {type: gesp, grace_fraction: 0.5, rule: paper}}
    standard: {stopper: {type: never}}
