# The README's main job: the L-System comparison grid (3 encodings x 3 stoppers, 2 seeds) at a
# small budget so it finishes in minutes on 2 cores: 400 k training frames per run, population
# 20, and each generation's best re-evaluated without stopping for 4800 frames (the paper used
# 10000; configs/suites/lsystem_stoppers.yaml keeps that).
# It shows GESP at work: how many more creatures it evaluates for the same simulated frames.
# Its GESP arm is the simple rule (stop when f[t] < ref[t - t_grace]), GESP's default, the one
# the measurements support (docs/stopping.md, Defaults): it stops more, and no arm that used it
# had a significantly worse best. The paper's stated rule (max/min) is kept for replication in
# configs/modular2d/*_gesp_paper.yaml.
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
    gesp_simple: {stopper: {type: gesp, t_grace: 130, rule: simple}}
set:
  budget.steps: 400000
  learner.population: 20
  task.reeval_t_max: 4800
