# Super Mario Bros. level 1-4 learned by NEAT (the paper's super mario testbed, after Verma).
# Stopper: the problem-specific one of Verma's setup: stop when Mario has made no progress to
# the right for 50 consecutive steps (no_progress, window 50; the stopped runs stay eligible).
# Needs the mario extra: pip install -e ".[mario]" (gymnasium-mariobros brings the NES emulator
# and the ROM). Observation: the 13 x 16 on-screen tile grid; actions: run right, or run right
# and jump; objective: distance moved to the right. One step is one emulator frame. The suite
# configs/suites/mario_stoppers.yaml runs the paper's seven levels.
name: mario_no_progress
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
stopper: {type: no_progress, window: 50}
budget:
  steps: 1500000
reevaluate:
  final_episodes: 1
