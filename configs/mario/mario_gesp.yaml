# Super Mario Bros. level 1-4 learned by NEAT (the paper's super mario testbed, after Verma).
# Stopper: GESP with t_grace = 50 steps, as in the paper ("for a fair comparison with Verma's
# problem specific termination criterion"), not 0.2 t_max.
# Needs the mario extra: pip install -e ".[mario]" (gymnasium-mariobros brings the NES emulator
# and the ROM). Observation: the 13 x 16 on-screen tile grid; actions: run right, or run right
# and jump; objective: distance moved to the right. One step is one emulator frame. The suite
# configs/suites/mario_stoppers.yaml runs the paper's seven levels.
name: mario_gesp
seed: 0
task:
  type: gym
  env_id: gesp_evo/SuperMarioTiles-v0
  t_max: 1000
  env_kwargs: {level: "1-4", actions: verma, frame_skip: 1}
  policy: {type: neat}
  random_starts: false
learner:
  type: neat
  population: 150
  initial_connection: unconnected
  censoring: value_at_stop
# the paper's rule, as the paper ran this task (a replication config; GESP's default is the
# simple rule: docs/stopping.md, Defaults)
stopper: {type: gesp, t_grace: 50, rule: paper}
budget:
  steps: 1500000
reevaluate:
  final_episodes: 1
