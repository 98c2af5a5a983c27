# The paper's super mario testbed: NEAT on the seven levels it used, under Standard, the
# problem-specific stopper (no progress to the right for 50 steps) and GESP (t_grace = 50).
# Needs the mario extra: pip install -e ".[mario]". About 1.5 M emulator frames per run at
# ~250 frames/s on one core: days for the whole grid on 2 cores. Change the budget or seeds of
# every run with --set (e.g. --set budget.steps=300000); for fewer levels, copy this file and
# trim the level axis.
name: mario_stoppers
base: ../mario/mario_standard.yaml
seeds: [0, 1, 2, 3, 4]
axes:
  level:
    "1-4": {task.env_kwargs.level: "1-4"}
    "2-1": {task.env_kwargs.level: "2-1"}
    "4-1": {task.env_kwargs.level: "4-1"}
    "4-2": {task.env_kwargs.level: "4-2"}
    "5-1": {task.env_kwargs.level: "5-1"}
    "6-2": {task.env_kwargs.level: "6-2"}
    "6-4": {task.env_kwargs.level: "6-4"}
  stopper:
    standard: {stopper: {type: never}}
    no_progress: {stopper: {type: no_progress, window: 50}}
    gesp: {stopper: {type: gesp, t_grace: 50, rule: paper}}
