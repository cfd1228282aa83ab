"""The ranges of a sweep: validation of the swept arrays and the Fig. 3 wind ramp.

Used by :func:`owpp_model.analysis.sweep.sweep` (which re-exports these names).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model.params import OperatingConditions

__all__ = ["SWEEP_AXES", "SweepRangeError", "sweep_conditions", "wind_ramp"]


class SweepRangeError(ValueError):
    """Sweep values or a ramp that cannot be swept (the message says why)."""


SWEEP_AXES: tuple[str, ...] = ("Pw", "Qw", "P")
"""Quantities a sweep can step: wind-farm active power, its reactive power, SG loading."""


def _as_axis(name: str, values: object) -> np.ndarray:
    """Validate one swept array: 1-D, non-empty, finite."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as e:
        raise SweepRangeError(f"sweep values {name} must be numbers: {e}") from None
    if a.ndim != 1:
        raise SweepRangeError(f"sweep values {name} must be a 1-D array, got shape {a.shape}")
    if a.size == 0:
        raise SweepRangeError(f"sweep values {name} are empty; give at least one point")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise SweepRangeError(f"sweep values {name} contain a non-finite value ({a[bad[0]]}) "
                         f"at index {bad[0]}")
    return a


def _check_increasing(name: str, a: np.ndarray) -> None:
    """The sweep axis must step strictly upwards (Fig. 3: P = P + ΔP)."""
    if a.size < 2:
        return
    d = np.diff(a)
    if np.all(d < 0):
        raise SweepRangeError(f"sweep range {name} is reversed (from {a[0]:.4g} down to {a[-1]:.4g}); "
                         "give it in increasing order")
    if np.any(d == 0):
        k = int(np.flatnonzero(d == 0)[0]) + 1
        raise SweepRangeError(f"sweep range {name} repeats the value {a[k]:.4g} at index {k}; "
                         "the steps must be strictly increasing")
    if np.any(d < 0):
        k = int(np.flatnonzero(d < 0)[0]) + 1
        raise SweepRangeError(f"sweep range {name} is not monotone: it goes down from {a[k - 1]:.4g} "
                         f"to {a[k]:.4g} at index {k}; the steps must be strictly increasing")


def _check_monotone(name: str, a: np.ndarray) -> None:
    """A companion array (Qw beside Pw) may rise, fall or stay, but must not turn back."""
    d = np.diff(a)
    if np.any(d > 0) and np.any(d < 0):
        first = np.sign(d[np.flatnonzero(d)[0]])
        k = int(np.flatnonzero(np.sign(d) == -first)[0]) + 1
        raise SweepRangeError(f"sweep values {name} are not monotone: they turn back at index {k} "
                         f"({a[k - 1]:.4g} -> {a[k]:.4g})")


def sweep_conditions(base: OperatingConditions, *, Pw: object = None, Qw: object = None,
                     P: object = None) -> tuple[str, list[OperatingConditions]]:
    """Validate the sweep arrays and build the operating conditions of every point.

    Parameters
    ----------
    base : OperatingConditions
        Values held fixed where nothing is swept.
    Pw : array_like, shape (N,), optional
        Wind-farm active power, pu, strictly increasing.
    Qw : array_like, shape (N,), optional
        Wind-farm reactive power, pu. With ``Pw``: stepped together with it
        (same length, monotone: rising, falling or constant). Alone: the sweep
        axis, strictly increasing.
    P : array_like, shape (N,), optional
        SG loading, pu, strictly increasing; swept with Pw, Qw held at ``base``.

    Returns
    -------
    axis : str
        ``"Pw"``, ``"Qw"`` or ``"P"``.
    conditions : list of OperatingConditions, length N

    Raises
    ------
    ValueError
        Nothing to sweep, P combined with Pw/Qw, an empty, non-finite,
        reversed, repeated or non-monotone range, or arrays of unequal length.
        The message names the problem.
    """
    given = {k: v for k, v in zip(SWEEP_AXES, (Pw, Qw, P), strict=True) if v is not None}
    if not given:
        raise SweepRangeError("nothing to sweep: give Pw (optionally with Qw), Qw, or P")
    if "P" in given and len(given) > 1:
        raise SweepRangeError("sweep either the wind farm (Pw and/or Qw) or the SG loading P, not both")
    arrays = {k: _as_axis(k, v) for k, v in given.items()}
    axis = "P" if "P" in arrays else ("Pw" if "Pw" in arrays else "Qw")
    _check_increasing(axis, arrays[axis])
    if axis == "Pw" and "Qw" in arrays:
        if arrays["Qw"].size != arrays["Pw"].size:
            raise SweepRangeError(f"Qw has {arrays['Qw'].size} values but Pw has {arrays['Pw'].size}; "
                             "they are stepped together and need the same length")
        _check_monotone("Qw", arrays["Qw"])
    n = arrays[axis].size
    conds = [dataclasses.replace(base, **{k: float(a[i]) for k, a in arrays.items()}) for i in range(n)]
    return axis, conds


def wind_ramp(conditions: OperatingConditions, n: int = 101, Pw0: float = 0.0,
              Qw0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 3 steps: Pw from ``Pw0`` to ``conditions.Pw`` with Qw in proportion.

    Parameters
    ----------
    conditions : OperatingConditions
        The end point (P_total, Q_total), e.g. :data:`owpp_model.LIGHT`.
    n : int
        Number of points (>= 2).
    Pw0, Qw0 : float
        Start point P0, Q0, pu.

    Returns
    -------
    Pw, Qw : ndarray, shape (n,)
    """
    if n < 2:
        raise SweepRangeError(f"a ramp needs n >= 2 points, got {n}")
    if not conditions.Pw > Pw0:
        raise SweepRangeError(f"the ramp must rise: Pw0 = {Pw0} is not below the end Pw = {conditions.Pw}")
    return np.linspace(Pw0, conditions.Pw, n), np.linspace(Qw0, conditions.Qw, n)
