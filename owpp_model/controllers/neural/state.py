"""Configuration, options and weights of :class:`NeuralDampingController` as a state dict.

A mixin so that the online loop (:mod:`.adaptive`) stays about the loop; it
expects the attributes that ``NeuralDampingController.__init__`` sets.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch

from owpp_model.controllers.neural.networks import (
    NeuralConfigError,
    NeuralController,
    NeuralIdentifier,
)

__all__ = ["ConfigState"]


class ConfigState:
    """``config()``, ``options()``, ``state_dict()``, ``load_state_dict()``, ``baseline_weights()``,
    ``adopt_weights()``."""

    identifier: NeuralIdentifier
    controller: NeuralController
    _baseline: tuple[np.ndarray, np.ndarray]
    Td: float
    reset: Callable[[], None]  # the controller's; load_state_dict calls it

    @property
    def n(self) -> int:
        """Past Δω samples in the identifier regressor."""
        return self.identifier.n

    @property
    def m(self) -> int:
        """Past inputs in the identifier regressor."""
        return self.identifier.m

    def config(self) -> dict[str, Any]:
        """Everything the trained weights depend on, as plain JSON-able values.

        ``u_min`` is listed only when the limits are asymmetric, and the
        measurement delay ``Td`` (s) only when it is not 0, so that the
        configuration (and the cache key) of symmetric limits without delay is
        what it was before either existed.
        """
        cfg = {
            "input": self.input, "output": self.output, "Ts": self.Ts, "u_max": self.u_max,
            "n": self.identifier.n, "m": self.identifier.m, "id_hidden": self.identifier.hidden,
            "residual": self.identifier.residual,
            "n_y": self.controller.n_y, "n_u": self.controller.n_u,
            "co_hidden": self.controller.hidden, "omega_scale": self.omega_scale,
            "y_scale": self.y_scale, "features": self.features,
            "y_features": self.y_features, "f_mode": self.f_mode,
            "seed": self.seed,
        }
        if self.u_min != -self.u_max:
            cfg["u_min"] = self.u_min
        if self.Td != 0.0:
            cfg["Td"] = self.Td
        return cfg

    def options(self) -> dict[str, Any]:
        """Run-time options (learning rates, optimiser, guardrail bounds).

        Stored with the weights as defaults for :func:`pretrain.load_controller`;
        unlike :meth:`config` they may differ between the weights and their use.
        """
        return {
            "eta_id": self.eta_id, "eta_co": self.eta_co, "optimizer": self.optimizer,
            "effort": self.effort, "learn_range": self.learn_range,
            "weight_bound": self.weight_bound, "error_bound": self.error_bound,
            "warmup": self.warmup,
        }

    def state_dict(self) -> dict[str, Any]:
        """Configuration, options and copies of both networks' weights."""
        return {
            "config": self.config(),
            "options": self.options(),
            "identifier": {k: v.detach().clone() for k, v in self.identifier.state_dict().items()},
            "controller": {k: v.detach().clone() for k, v in self.controller.state_dict().items()},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Load weights from :meth:`state_dict`; they also become the reset baseline.

        Raises
        ------
        NeuralConfigError
            If the stored configuration (sizes, scales, basis, Ts, pair,
            limits) differs from this controller's.
        """
        mine = self.config()
        theirs = dict(state["config"])
        keys = sorted((mine.keys() | theirs.keys()) - {"seed"})
        diff = {k: (theirs.get(k), mine.get(k)) for k in keys if theirs.get(k) != mine.get(k)}
        if diff:
            txt = ", ".join(f"{k}: stored {a!r} vs {b!r}" for k, (a, b) in diff.items())
            raise NeuralConfigError(f"weights do not fit this controller ({txt})")
        with torch.no_grad():
            self.identifier.load_state_dict(state["identifier"])
            self.controller.load_state_dict(state["controller"])
        self._baseline = self._snapshot()
        self.reset()

    def _snapshot(self) -> tuple[np.ndarray, np.ndarray]:
        return (self.identifier.flat_numpy().copy(), self.controller.flat_numpy().copy())

    def baseline_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the flat weights :meth:`reset` returns to: (identifier, controller)."""
        return (self._baseline[0].copy(), self._baseline[1].copy())

    def adopt_weights(self) -> None:
        """Make the current weights the ones :meth:`reset` returns to."""
        self._baseline = self._snapshot()
