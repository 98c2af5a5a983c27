"""gesp-evo extras: what importing this package registers (the ``gesp_evo.plugins`` entry point).

- ``stopper: {type: optuna, pruner: MedianPruner, options: {...}}``, meant for
  ``nested.body_stopper``: any Optuna pruner over each body's learning curve
  (:class:`gesp_evo_extras.pruner.OptunaPruner`).
- ``learner: {type: openai_es, ...}``: the OpenAI evolution strategy, a vector learner (flat
  runs, or ``nested.learner``) (:class:`gesp_evo_extras.es.OpenAIES`).
- ``task: {type: walker}``: evolvable MuJoCo Hopper bodies (limb lengths and widths), each
  one's linear policy learned in a nested run (:mod:`gesp_evo_extras.walkers`, the ``mujoco``
  extra); the genome ``walker_limbs``.
"""

from gesp_evo.experiment import register_genome, register_learner, register_stopper, register_task
from gesp_evo_extras.es import OpenAIES
from gesp_evo_extras.pruner import OptunaPruner
from gesp_evo_extras.walkers import LimbGenome, WalkerTask

register_stopper("optuna", OptunaPruner, body=True)
register_learner("openai_es", OpenAIES)
register_genome(LimbGenome)
register_task("walker", WalkerTask, "gesp_evo_extras.walkers:WalkerProblem", bodies=True)

__all__ = ["LimbGenome", "OpenAIES", "OptunaPruner", "WalkerTask"]
