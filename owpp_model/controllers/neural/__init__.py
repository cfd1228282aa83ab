"""Adaptive neural damping controller (the paper's Section 4).

Laid out like torch's ``nn/modules``: the modules hold the weights and
``forward``, learning lives outside them.

* :mod:`.networks` -- :class:`NeuralIdentifier` (series-parallel NARMA
  perceptron predicting Δω(k+1)) and :class:`NeuralController` (recurrent
  ``tanh`` network minus its output at rest, so zero at the operating
  point), weights and forward only;
* :mod:`.features` -- regressors, the difference basis and the normalisation
  shared by the online loop and the offline training;
* :mod:`.fastpath` -- hand-written forward/backward/SGD/Adam on numpy views
  of the modules' parameter storage (the default, ~10x faster than autograd
  for a few dozen weights);
* :mod:`.updates` -- one online sample's update rule (numpy, or the torch
  autograd reference it is tested against);
* :mod:`.guardrails` -- when adaptation stops (non-finite or diverging
  values; output 0, ``status``/``fault_message`` say why);
* :mod:`.trace` -- the per-sample learning-trace logger;
* :mod:`.state` -- configuration, options and weights as a state dict;
* :mod:`.adaptive` -- :class:`NeuralDampingController`, the damping
  controller (protocol v2: ``step`` returns the commanded increment,
  ``applied(u)`` reports what reached the actuator, and the identifier learns
  from the applied value).

Pre-training (the paper's pre-control phase) and the weight cache are in
:mod:`owpp_model.controllers.pretrain`.
"""

from owpp_model.controllers.neural.adaptive import NeuralDampingController
from owpp_model.controllers.neural.features import (
    OUTPUT_SCALES,
    STATE_OUTPUTS,
    difference_basis,
    identifier_regressors,
)
from owpp_model.controllers.neural.networks import (
    NeuralConfigError,
    NeuralController,
    NeuralIdentifier,
)

__all__ = [
    "OUTPUT_SCALES",
    "STATE_OUTPUTS",
    "NeuralConfigError",
    "NeuralController",
    "NeuralDampingController",
    "NeuralIdentifier",
    "difference_basis",
    "identifier_regressors",
]
