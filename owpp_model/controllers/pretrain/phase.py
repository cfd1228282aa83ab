"""The whole pre-control phase, and the one call the report and the dashboard need.

:func:`pretrain` runs the paper's pre-control phase on a
:class:`~.problems.PretrainProblem`; :func:`pretrain_key` predicts its cache
key without training; :func:`pretrained_controller` returns a controller
pre-trained for a model operating point: shipped weights, else the per-user
cache (:mod:`.cache`), else pre-train (and, with ``save=True``, store in the
per-user cache -- never in the package).
"""

from __future__ import annotations

import contextlib
import inspect
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from owpp_model.controllers.neural import NeuralDampingController
from owpp_model.controllers.pretrain.cache import candidate_paths, default_weights_path
from owpp_model.controllers.pretrain.problems import PretrainProblem, plant_problem
from owpp_model.controllers.pretrain.progress import ProgressFn, Tracker
from owpp_model.controllers.pretrain.recording import record_episode
from owpp_model.controllers.pretrain.training import (
    ControllerFit,
    IdentifierFit,
    train_controller_offline,
    train_identifier_offline,
)
from owpp_model.controllers.pretrain.weights import (
    WEIGHT_FIXED,
    CorruptWeightsError,
    StaleWeightsError,
    cache_key,
    controller_from_state,
    load_controller,
    save_weights,
)

__all__ = [
    "PRETRAIN_VERSION",
    "PretrainResult",
    "pretrain",
    "pretrain_key",
    "pretrained_controller",
    "summary",
]

#: Bump when the pre-training procedure changes, so that cached weights are retrained.
PRETRAIN_VERSION = 4
"""2: the simulators clip the controller's command to the actuator's headroom
(protocol v2), so the recorded pre-training data and the weights changed.
3: the controller's output is its network's minus the network's output at rest
(zero at the operating point); the closed-loop (cascade) episodes, and so the
weights, changed.
4: the controller has a measurement delay ``Td`` (default 20 ms for a remote
signal, :func:`~owpp_model.controllers.sampled_loop.default_delay`), with which
every episode (the records for the identifier fit too) runs, and its learning
pairs each received measurement with the inputs of its time stamp
(:mod:`owpp_model.controllers.neural.adaptive`)."""

_log = logging.getLogger(__name__)


@dataclass
class PretrainResult:
    """Result of :func:`pretrain`.

    Attributes
    ----------
    controller : NeuralDampingController
        Ready to use; its reset state is the pre-trained weights.
    identifier_fit : IdentifierFit
    controller_fit : ControllerFit
    key : str
        :func:`cache_key` of everything the weights depend on.
    key_params : dict
        What was hashed.
    """

    controller: NeuralDampingController
    identifier_fit: IdentifierFit
    controller_fit: ControllerFit
    key: str
    key_params: dict[str, Any]


def pretrain(
    problem: PretrainProblem,
    *,
    seed: int = 0,
    n_record: int = 2,
    record_amplitude: float | None = None,
    n_excite: int = 2,
    n_cascade: int = 4,
    dither: float = 0.0,
    identifier_epochs: int = 1500,
    identifier_lr: float = 0.02,
    progress: ProgressFn | None = None,
    cancel: Any = None,
    **controller_kwargs: Any,
) -> PretrainResult:
    """Run the paper's whole pre-control phase on a plant.

    Records one free-response episode plus ``n_record`` randomly excited ones
    (with the controller's measurement delay ``Td``, so that the records are
    what the controller will receive), trains the identifier offline on them, then runs
    :func:`train_controller_offline`. ``progress`` hears of every recorded
    episode, about every hundredth identifier epoch and every learning
    episode, with the fraction of the whole done
    (:class:`~.progress.Tracker`).

    Parameters
    ----------
    problem : PretrainProblem
    seed : int
        Seeds every random choice (weights, excitation).
    n_record : int
        Randomly excited recording episodes (in addition to the free one).
    record_amplitude : float, optional
        Their excitation amplitude (default ``problem.u_max``).
    n_excite, n_cascade, dither
        See :func:`train_controller_offline`.
    identifier_epochs, identifier_lr
        See :func:`train_identifier_offline`.
    progress : callable, optional
        ``progress(fraction, message)``: fraction in [0, 1] of the whole
        pre-training done (weighted by the typical cost of each step,
        :data:`~.progress.UNIT_COST`) and what it is doing.
    cancel : object with ``is_set()``, optional
        E.g. a :class:`threading.Event`, checked at every report.
    **controller_kwargs
        Passed to :class:`NeuralDampingController`.

    Returns
    -------
    PretrainResult

    Raises
    ------
    PretrainCancelled
        When ``cancel`` is set (within one episode or about 1 % of the epochs).
    """
    amp = problem.u_max if record_amplitude is None else float(record_amplitude)
    probe, controller_kwargs, key_params = _setup(problem, seed, controller_kwargs, {
        "n_record": n_record, "record_amplitude": amp, "n_excite": n_excite,
        "n_cascade": n_cascade, "dither": dither, "identifier_epochs": identifier_epochs,
        "identifier_lr": identifier_lr})
    n_rec = 1 + n_record
    track = Tracker([("record", n_rec), ("epoch", identifier_epochs),
                     ("episode", n_excite + n_cascade)], progress, cancel)
    recs = []
    for i in range(n_rec):
        track.report(0, i / n_rec, f"recording plant episode {i + 1} of {n_rec}")
        recs.append(record_episode(problem, 0, Td=probe.Td) if i == 0 else
                    record_episode(problem, i, amplitude=amp, seed=seed + i - 1, Td=probe.Td))
    fit = train_identifier_offline(
        [r.omega for r in recs], [r.u for r in recs], Ts=problem.Ts, u_max=probe.u_scale,
        n=probe.n, m=probe.m, hidden=probe.identifier.hidden,
        residual=probe.identifier.residual, omega_scale=probe.omega_scale,
        features=probe.features, f_mode=probe.f_mode, epochs=identifier_epochs,
        lr=identifier_lr, seed=seed, progress=track.stage(1), n_delay=probe.n_delay)
    cfit = train_controller_offline(fit.identifier, problem, n_excite=n_excite,
                                    n_cascade=n_cascade, dither=dither,
                                    first_index=1 + n_record, progress=track.stage(2),
                                    seed=seed, **controller_kwargs)
    if cfit.controller.config() != probe.config():
        raise RuntimeError("the trained controller's configuration differs from the key's")
    return PretrainResult(cfit.controller, fit, cfit, cache_key(key_params), key_params)


def _setup(problem: PretrainProblem, seed: int, controller_kwargs: Mapping[str, Any],
           opts: Mapping[str, Any]) -> tuple[NeuralDampingController, dict[str, Any], dict]:
    """A probe controller, the merged controller options and what the weights depend on.

    The key parameters are the plant, the controller's configuration and
    options, the pre-training options and :data:`PRETRAIN_VERSION`.
    """
    merged = {**problem.controller_defaults, **controller_kwargs}
    probe = NeuralDampingController(problem.input, problem.output, problem.Ts, problem.u_max,
                                    seed=seed, **merged)
    key_params = {"plant": dict(problem.cache_params), "controller": probe.config(),
                  "options": probe.options(), "pretrain": {"seed": seed, **opts},
                  "pretrain_version": PRETRAIN_VERSION}
    return probe, merged, key_params


def pretrain_key(problem: PretrainProblem, *, seed: int = 0, n_record: int = 2,
                 record_amplitude: float | None = None, n_excite: int = 2, n_cascade: int = 4,
                 dither: float = 0.0, identifier_epochs: int = 1500,
                 identifier_lr: float = 0.02, **controller_kwargs: Any) -> tuple[str, dict]:
    """The :func:`cache_key` that :func:`pretrain` with these arguments produces.

    Computed without training, so a cache can be checked first.

    Returns
    -------
    key : str
    key_params : dict
        What was hashed.
    """
    amp = problem.u_max if record_amplitude is None else float(record_amplitude)
    _, _, kp = _setup(problem, seed, controller_kwargs, {
        "n_record": n_record, "record_amplitude": amp, "n_excite": n_excite,
        "n_cascade": n_cascade, "dither": dither, "identifier_epochs": identifier_epochs,
        "identifier_lr": identifier_lr})
    return cache_key(kp), kp


def _from_cache(key: str, key_params: Mapping[str, Any], cls: type[NeuralDampingController],
                cache_dir: str | Path | None, shipped: bool,
                may_delete: bool, overrides: Mapping[str, Any] | None = None
                ) -> tuple[NeuralDampingController, Path, bool] | None:
    """The first cached file for ``key`` that verifies: (controller, path, writable), or None.

    A file that fails verification (truncated, damaged, a 16-digit name
    collision) is skipped; if it is in the writable cache and ``may_delete``,
    it is removed so that the caller's fresh weights replace it.
    """
    for path, writable in candidate_paths(key, cache_dir, shipped=shipped):
        try:
            return (load_controller(path, key, expected_params=key_params, cls=cls,
                                    **(overrides or {})), path, writable)
        except (CorruptWeightsError, StaleWeightsError) as exc:
            _log.warning("ignoring cached neural weights: %s", exc)
            if writable and may_delete:
                with contextlib.suppress(OSError):
                    path.unlink()
    return None


def pretrained_controller(params: Any, op: Any, *, output: str = "delta", input: str = "M2",
                          u_max: float = 0.1, u_min: float | None = None,
                          Td: float | None = None, seed: int = 0,
                          cls: type[NeuralDampingController] = NeuralDampingController,
                          cache_dir: str | Path | None = None, shipped: bool = True,
                          retrain: bool = False, save: bool = True, linear: bool = True,
                          progress: ProgressFn | None = None, cancel: Any = None,
                          **controller_kwargs: Any) -> NeuralDampingController:
    """A neural damping controller pre-trained for this plant and operating point.

    Looks the weights up by the :func:`~.weights.cache_key` of everything
    they depend on: first among the shipped weights (read-only), then in the
    cache directory; a file that fails verification is ignored. On a miss (or
    with ``retrain=True``) runs :func:`pretrain` on
    :func:`~.problems.plant_problem` and, with ``save=True``, stores the result
    atomically in the cache directory (replacing a corrupt file). A changed
    parameter, condition, option, size, limit or seed changes the key, so
    stale weights are never reused.

    Parameters
    ----------
    params, op
        ``SystemParams`` and ``OperatingPoint``.
    output, input : str
        The pair.
    u_max, u_min : float
        Output limits, input unit (``u_min`` default ``-u_max``).
    Td : float, optional
        Measurement delay, s (whole samples of Ts; part of the key); default
        :func:`~owpp_model.controllers.sampled_loop.default_delay` of the pair
        (0 for a signal measured at the actuator, 20 ms otherwise: δ → M2 and
        Vt → M2 get 20 ms). The pre-training runs with it.
    seed : int
    cls : type
        Controller class to build (a subclass of :class:`NeuralDampingController`).
    cache_dir : str or Path, optional
        The writable cache directory; default the per-user one
        (:func:`owpp_model.cache_dir.user_cache_dir` ``/ "weights"``).
    shipped : bool
        Also look among the package's shipped weights (first).
    retrain, save : bool
        Ignore every cached file / store newly trained weights.
    linear : bool
        Pre-train on the linearised model (the paper) or the nonlinear one.
    progress, cancel
        Passed to :func:`pretrain` (not called when the weights are found).
    **controller_kwargs
        :class:`NeuralDampingController` options (part of the key).

    Returns
    -------
    NeuralDampingController
        Reset, its reset state being the pre-trained weights. Its attribute
        ``pretrain_info`` says where the weights came from:
        ``{"source": "shipped" | "cache" | "trained", "file": name or None,
        "key": the 64-hex-digit cache key, "version": PRETRAIN_VERSION,
        "linear": linear}``.

    Raises
    ------
    PretrainCancelled
        When ``cancel`` is set during pre-training.
    """
    problem = plant_problem(params, op, output=output, input=input, u_max=u_max, linear=linear,
                            u_min=u_min, Td=Td)
    key, key_params = pretrain_key(problem, seed=seed, **controller_kwargs)
    info: dict[str, Any] = {"key": key, "version": PRETRAIN_VERSION, "linear": bool(linear)}
    # what the weights do not fix (run-time options and switches such as adapt_identifier)
    # applies to the returned controller whichever way its weights came
    ctor = inspect.signature(cls.__init__).parameters          # not the pre-training options
    runtime = {k: v for k, v in controller_kwargs.items()
               if k in ctor and k not in (*WEIGHT_FIXED, "hidden")}
    if not retrain:
        hit = _from_cache(key, key_params, cls, cache_dir, shipped, may_delete=save,
                          overrides=runtime)
        if hit is not None:
            ctrl, path, writable = hit
            ctrl.pretrain_info = {"source": "cache" if writable else "shipped",  # type: ignore[attr-defined]
                                  "file": path.name, **info}
            return ctrl
    res = pretrain(problem, seed=seed, progress=progress, cancel=cancel, **controller_kwargs)
    if res.key != key:
        raise RuntimeError("pretrain produced a different key than pretrain_key predicted")
    path = None
    if save:
        path = default_weights_path(key, cache_dir)
        save_weights(path, res.controller, key=key, params=key_params, meta=summary(res))
    ctrl = controller_from_state(res.controller.state_dict(), cls=cls, **runtime)
    ctrl.pretrain_info = {"source": "trained", "file": None if path is None  # type: ignore[attr-defined]
                          else path.name, **info}
    return ctrl


def summary(res: PretrainResult) -> dict[str, Any]:
    """The figures stored as a weights file's ``meta``: losses, ITAE, guardrail faults."""
    fit, cfit = res.identifier_fit, res.controller_fit
    return {"identifier_val_loss": fit.best_val_loss,
            "identifier_untrained_val_loss": fit.untrained_val_loss,
            "identifier_persistence_val_loss": fit.persistence_val_loss,
            "excite_e_id": cfit.excite_e_id.tolist(), "cascade_itae": cfit.cascade_itae.tolist(),
            "faults": list(cfit.faults)}
