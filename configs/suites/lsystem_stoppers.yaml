# Standard vs problem-specific (wall of death) vs GESP, per encoding, at equal compute
# (2 M simulated frames per run), 10 seeds: the paper's L-System experiment, extended to the
# direct and CPPN encodings. Expect a few hours on 2 cores (--jobs 2).
name: lsystem_stoppers
base: ../modular2d/lsystem_standard.yaml
seeds: [2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
axes:
  encoding:
    lsystem: {task.genome.type: lsystem}
    direct: {task.genome.type: direct}
    cppn: {task.genome.type: cppn}
  stopper:
    standard: {stopper: {type: never}}
    problem_specific: {stopper: {type: progress_rate, rate: 0.04}}
    gesp: {stopper: {type: gesp, t_grace: 130, rule: paper}}
