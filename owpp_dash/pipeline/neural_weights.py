"""The neural controller of a run: pre-trained weights, kept in memory and shared.

:func:`neural_controller` gives each run its own controller built from the
pre-trained weights of its operating point. The weights come from
``owpp_model.controllers.pretrain.pretrained_controller`` (shipped weights, or
a pre-training of 10-30 s), are kept in memory for the last
:data:`_NEURAL_MAX` keys, and a pre-training asked for by several sessions at
once runs once (:func:`pretraining`): each session waits on it with its own
cancel event and then adapts its own copy.
"""

from __future__ import annotations

import threading
from typing import Any

from owpp_dash.pipeline.analysis import Analysis

__all__ = ["neural_controller", "pretraining"]

_NEURAL_LOCK = threading.Lock()
_NEURAL_STATES: dict[tuple[Any, ...], tuple[dict[str, Any], dict[str, Any]]] = {}
_NEURAL_MAX = 32
_PRETRAINING: list[Any] = []


def pretraining() -> Any:
    """The pre-trainings running for any session: a
    :class:`~owpp_model.controllers.pretrain.shared.SharedComputations` (identical requests
    share one computation), made on first use (its package imports torch)."""
    from owpp_model.controllers.pretrain.shared import SharedComputations
    with _NEURAL_LOCK:
        if not _PRETRAINING:
            _PRETRAINING.append(SharedComputations("pretrain"))
        return _PRETRAINING[0]


def neural_controller(a: Analysis, input: str, output: str, *, seed: int = 0,
                      progress: Any = None, cancel: Any = None) -> Any:
    """The paper's neural controller, pre-trained for this operating point.

    ``owpp_model.controllers.pretrain.pretrained_controller`` reads the weights
    shipped for the paper's conditions (``owpp_model/data``) or, for any other
    point, runs the pre-control phase on the linearised model (10-30 s here;
    ``progress(fraction, message)`` hears of it, ``cancel`` stops it). The
    dashboard never writes weight files; it keeps the weights of the last
    points in memory (process-wide, keyed by everything they depend on) so that
    a second run at the same point starts at once. Every run starts from the
    pre-trained weights and then learns online.

    Parameters
    ----------
    a : Analysis
    input, output : str
        The pair.
    seed : int
    progress, cancel : optional
        See :func:`owpp_model.controllers.pretrain.pretrain`.

    Returns
    -------
    owpp_model.NeuralDampingController
        With ``pretrain_info`` (its weights' source; ``memory`` when kept here).

    Raises
    ------
    ValueError
        If the pair or the operating point does not allow it.
    """
    # torch is imported here, not at start-up (it takes a second or two).
    from owpp_model.controllers.pretrain import controller_from_state, pretrained_controller

    key = (a.params, a.op.conditions, a.options, input, output, seed)
    with _NEURAL_LOCK:
        kept = _NEURAL_STATES.get(key)
    if kept is None:
        def compute(progress: Any, cancel: Any) -> tuple[dict[str, Any], dict[str, Any]]:
            ctrl = pretrained_controller(a.params, a.op, output=output, input=input, seed=seed,
                                         save=False, progress=progress, cancel=cancel)
            return ctrl.state_dict(), dict(ctrl.pretrain_info)
        # one pre-training per key however many sessions ask at once (each its own copy)
        state, info = pretraining().run(key, compute, progress=progress, cancel=cancel)
        with _NEURAL_LOCK:
            if len(_NEURAL_STATES) >= _NEURAL_MAX:
                _NEURAL_STATES.pop(next(iter(_NEURAL_STATES)))
            _NEURAL_STATES[key] = (state, info)
        out = controller_from_state(state)
        out.pretrain_info = info
        return out
    out = controller_from_state(kept[0])
    out.pretrain_info = {**kept[1], "memory": True}
    return out
