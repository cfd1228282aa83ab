"""Guardrails of the online loop: when adaptation must stop.

A non-finite input, prediction, cost or weight, a normalised identifier error
above ``error_bound`` or a weight above ``weight_bound`` in magnitude stops
adaptation for the rest of the run: the output falls back to 0 (the safe
output, i.e. no damping increment) and the controller's ``status`` becomes
``"nan"`` or ``"diverged"`` (:data:`STATUSES`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["STATUSES", "check_step", "maxabs", "within"]

#: Values of ``NeuralDampingController.status``.
STATUSES = ("ok", "nan", "diverged")


def maxabs(x: np.ndarray) -> float:
    """``max|x|`` of a 1-D array (NaN propagates as in ``max``/``min``)."""
    return max(float(x.max()), -float(x.min()))


def within(x: np.ndarray, bound: float) -> bool:
    """``max|x| <= bound`` (False for NaN), cheaply: max|x| <= ||x||_2."""
    sq = float(x @ x)
    if sq <= bound * bound:
        return True
    return math.isfinite(sq) and maxabs(x) <= bound


def check_step(a: float, yhat: float, err: float, weights: tuple[np.ndarray, np.ndarray], *,
               error_bound: float, weight_bound: float) -> tuple[str, str] | None:
    """Check one sample's results; ``None`` if adaptation may go on.

    Parameters
    ----------
    a : float
        Normalised output ``u / u_scale``.
    yhat : float
        Normalised prediction of Δω(k+1).
    err : float
        Normalised identifier error ``(Δω̂(k) − Δω(k)) / omega_scale``.
    weights : (numpy.ndarray, numpy.ndarray)
        The identifier's and the controller's flat weights.
    error_bound, weight_bound : float
        Limits of ``|err|`` and of every ``|w|``.

    Returns
    -------
    (status, message) or None
        ``status`` is ``"nan"`` or ``"diverged"``; the message says what
        crossed which bound.
    """
    if not (math.isfinite(a) and math.isfinite(yhat) and math.isfinite(err)):
        return "nan", f"non-finite prediction/output (u/u_scale={a}, err={err})"
    if abs(err) > error_bound:
        return "diverged", (f"identifier error |Δω-Δω̂|/omega_scale = {abs(err):.3g} "
                            f"> error_bound {error_bound:g}")
    wid, wco = weights
    if within(wid, weight_bound) and within(wco, weight_bound):
        return None
    wmax = max(maxabs(wid), maxabs(wco))
    if not math.isfinite(wmax):
        return "nan", "non-finite weight"
    return "diverged", f"weight |w| = {wmax:.3g} > weight_bound {weight_bound:g}"
