"""Pre-control phase of the neural damping controller, and its weight cache.

* :mod:`.problems` -- what a plant episode is (:class:`PretrainProblem`) and
  the model's (:func:`plant_problem`, :func:`model_problem`);
* :mod:`.recording` -- recording episodes for the offline identifier fit;
* :mod:`.training` -- the identifier offline, the controller in cascade with it;
* :mod:`.progress` -- the fraction of a pre-training done (:class:`Tracker`)
  for a ``progress(fraction, message)`` callback, and its cancellation;
* :mod:`.phase` -- the whole pre-control phase (:func:`pretrain`), its key
  (:func:`pretrain_key`) and :func:`pretrained_controller`, the one call the
  report and the dashboard need;
* :mod:`.weights` -- the weights file: :func:`cache_key`, atomic
  :func:`save_weights`, verified :func:`load_weights`;
* :mod:`.cache` -- where weights live: shipped with the package (read-only)
  and the per-user cache (``$OWPP_CACHE_DIR``, else
  ``$XDG_CACHE_HOME/owpp-dash``, else ``~/.cache/owpp-dash``);
* :mod:`.shared` -- identical pre-training requests share one computation
  (:class:`~.shared.SharedComputations`: one run, many waiters, cancelled when
  the last waiter leaves);
* :mod:`.cli` -- ``owpp-pretrain`` (:func:`main`), its arguments checked first.

The reference plant of the tests (``ToyOscillator``, ``toy_problem``) is a
test oracle and lives in :mod:`owpp_model.testing.toy_plant`.
"""

from owpp_model.cache_dir import CACHE_ENV, user_cache_dir
from owpp_model.controllers.pretrain.cache import SHIPPED_DIR, default_weights_path
from owpp_model.controllers.pretrain.cli import main
from owpp_model.controllers.pretrain.phase import (
    PRETRAIN_VERSION,
    PretrainResult,
    pretrain,
    pretrain_key,
    pretrained_controller,
)
from owpp_model.controllers.pretrain.problems import (
    PLANT_EPISODE_STEPS,
    Episode,
    NoEMModeError,
    PretrainProblem,
    UnknownConditionError,
    model_problem,
    plant_problem,
)
from owpp_model.controllers.pretrain.progress import (
    UNIT_COST,
    PretrainCancelled,
    ProgressFn,
    Tracker,
)
from owpp_model.controllers.pretrain.recording import (
    Recording,
    RecordingController,
    record_episode,
)
from owpp_model.controllers.pretrain.training import (
    ControllerFit,
    IdentifierFit,
    TrainingDataError,
    itae,
    train_controller_offline,
    train_identifier_offline,
)
from owpp_model.controllers.pretrain.weights import (
    WEIGHTS_FORMAT,
    WEIGHTS_VERSION,
    CorruptWeightsError,
    StaleWeightsError,
    WeightsOverrideError,
    cache_key,
    clean_stale_tmp,
    controller_from_state,
    load_controller,
    load_weights,
    save_weights,
)

__all__ = [
    "CACHE_ENV",
    "PLANT_EPISODE_STEPS",
    "PRETRAIN_VERSION",
    "SHIPPED_DIR",
    "UNIT_COST",
    "WEIGHTS_FORMAT",
    "WEIGHTS_VERSION",
    "ControllerFit",
    "CorruptWeightsError",
    "Episode",
    "IdentifierFit",
    "NoEMModeError",
    "PretrainCancelled",
    "PretrainProblem",
    "PretrainResult",
    "ProgressFn",
    "Recording",
    "RecordingController",
    "StaleWeightsError",
    "TrainingDataError",
    "Tracker",
    "UnknownConditionError",
    "WeightsOverrideError",
    "cache_key",
    "clean_stale_tmp",
    "controller_from_state",
    "default_weights_path",
    "itae",
    "load_controller",
    "load_weights",
    "main",
    "model_problem",
    "plant_problem",
    "pretrain",
    "pretrain_key",
    "pretrained_controller",
    "record_episode",
    "save_weights",
    "train_controller_offline",
    "train_identifier_offline",
    "user_cache_dir",
]
