# NIPES on the paper's "hard race" arena (ExploreHardRace), gesp arm (docs/nipes.md).
# Elman controller (171 weights); NIPES with the explore runs' parameters: lambda 10,
# sigma0 1, x0 ~ U[-1,1], novelty ratio 1 - 0.05 per generation, k 15, archive threshold 0.9 /
# probability 0.4, IPOP restarts (lambda x2, non-elitist) after 20 stagnant generations.
# GESP as the experiment code ran it: t_grace = 6 s = 0.2 t_max = 60 steps, the simple rule
# f[t] < ref[t - t_grace] (equal to the paper's rule here: coverage is monotone), reference
# updated after every evaluation (stopper_sync: 1, the original evaluated sequentially).
# Budget: 10^6 control steps = 100 000 simulated seconds, about what the paper's GESP runs used
# (93-125 k sim-s); compare both arms at equal simulated steps.
name: hard_race_nipes_gesp
seed: 0
task: {type: arena, arena: hard_race, t_max: 300, controller: elman}
learner:
  type: nipes
  sigma0: 1.0
  popsize: 10
  novelty_ratio: 1.0
  novelty_decrement: 0.05
  k: 15
  novelty_threshold: 0.9
  archive_adding_prob: 0.4
  stagnation_length: 20
  population_stagnation_threshold: 1.0e-5
  incr_pop: 2
  elitist_restart: false
  censoring: value_at_stop
stopper: {type: gesp, grace_fraction: 0.2, rule: simple}
stopper_sync: 1
budget: {steps: 1000000}
