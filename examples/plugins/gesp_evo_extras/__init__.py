"""gesp-evo extras: what importing this package registers (the ``gesp_evo.plugins`` entry point).

- ``stopper: {type: optuna, pruner: MedianPruner, options: {...}}``, meant for
  ``nested.body_stopper``: any Optuna pruner over each body's learning curve
  (:class:`gesp_evo_extras.pruner.OptunaPruner`).
- ``learner: {type: openai_es, ...}``: the OpenAI evolution strategy, a vector learner (flat
  runs, or ``nested.learner``) (:class:`gesp_evo_extras.es.OpenAIES`).
"""

from gesp_evo.experiment import register_learner, register_stopper
from gesp_evo_extras.es import OpenAIES
from gesp_evo_extras.pruner import OptunaPruner

register_stopper("optuna", OptunaPruner, body=True)
register_learner("openai_es", OpenAIES)

__all__ = ["OpenAIES", "OptunaPruner"]
