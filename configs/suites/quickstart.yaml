# The README's main job: the L-System comparison grid (3 encodings x 3 stoppers, 2 seeds) at a
# small budget (300 k frames per run, population 20) so it finishes in minutes on 2 cores.
# It shows GESP at work: how many more creatures it evaluates for the same simulated frames.
name: quickstart
base: ../modular2d/lsystem_standard.yaml
seeds: [2, 3]
axes:
  encoding:
    lsystem: {task.genome.type: lsystem}
    direct: {task.genome.type: direct}
    cppn: {task.genome.type: cppn}
  stopper:
    standard: {stopper: {type: never}}
    problem_specific: {stopper: {type: progress_rate, rate: 0.04}}
    gesp: {stopper: {type: gesp, t_grace: 130}}
set:
  budget.steps: 300000
  learner.population: 20
