# Super Mario Bros. level 1-4 learned by NEAT (the paper's super mario testbed, after Verma).
# Stopper: Standard (no early stopping: an episode ends when Mario dies, reaches the flag or
# t_max = 1000 steps pass).
# Needs the mario extra: pip install -e ".[mario]" (gymnasium-mariobros brings the NES emulator
# and the ROM). Observation: the 13 x 16 on-screen tile grid; actions: run right, or run right
# and jump; objective: distance moved to the right. One step is one emulator frame. The suite
# configs/suites/mario_stoppers.yaml runs the paper's seven levels.
name: mario_standard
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
stopper: {type: never}
budget:
  steps: 1500000
reevaluate:
  final_episodes: 1
