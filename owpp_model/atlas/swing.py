"""Transient (first-swing) stability of one fault run, decided within the swings after clearing.

A fault run answers two different questions, and a pole slip at the end of a
long window mixes them:

(a) *transient stability*: after the fault is cleared, does the rotor swing
    back? The post-fault network here is the pre-fault one (the fault is
    cleared, no line is tripped), so the post-fault equilibrium is the
    pre-fault operating point, and the question is whether the state at
    clearing lies in its region of attraction *for the swing it starts*;
(b) *small-signal stability of the post-fault equilibrium*: does an
    oscillation around that point, once back, decay or grow? Where the EM mode
    is unstable (the open loop of this model, ζ < 0 at almost every cell), any
    fault however short ends in a pole slip if the window is long enough: the
    oscillation grows by exp(-ζ ω_n t). That is a property of the point
    (:mod:`owpp_model.atlas.post_fault`), not of the fault.

:func:`swing_verdict` answers (a) alone, by the standard first-swing
criterion extended to the back swing (Kundur, *Power System Stability and
Control*, §13.1, "first-swing" and "back-swing" instability): the run is
*transiently stable* when the rotor angle δ reaches its first extremum after
clearing (the forward swing's maximum, where Δω changes sign) and then its
second (the back swing's extremum, where Δω changes sign again) without the
run losing synchronism (|δ| passing 180°, the simulator's ``pole_slip``) or
stopping otherwise. It is decided within about one period of the EM mode
after clearing (~1.5–3 s here), so it does not depend on the simulation window
once the window holds those swings; a run that keeps synchronism to the end of
its window without a second extremum (an aperiodic return: no back swing) is
also transiently stable, and so is one whose Δω never leaves the band below
(nothing swings: the unloaded generator, P = 0, is not accelerated by the
fault); one that ends ``ok`` while still moving away, before its first extremum, is
*undecided* (NaN; the window is too short for the question).

A sign change of Δω counts only after Δω has left a band of
:data:`OMEGA_BAND` pu around zero on the new side, so round-off and the
controllers' 10 ms steps cannot make one extremum count twice.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["OMEGA_BAND", "SWINGS", "swing_verdict"]

SWINGS = 2
"""Extrema of δ after clearing that a transiently stable run passes: the forward swing's and the
back swing's."""
OMEGA_BAND = 1e-6
"""Δω band around zero (pu) a sign change must leave to count as an extremum of δ."""


def swing_verdict(t: np.ndarray, omega: np.ndarray, t_clear: float, status: str, *,
                  swings: int = SWINGS, band: float = OMEGA_BAND) -> dict:
    """Whether a fault run is transiently stable (first swing and back swing), and when it is decided.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times of the run, s (up to the end of the run or to where it stopped).
    omega : ndarray, shape (n,)
        Speed deviation Δω, pu.
    t_clear : float
        Clearing time of the fault, s.
    status : str
        The run's status: ``"ok"`` when it reached its ``t_end``, else why it stopped
        (``"pole_slip"``, ``"diverged"``, ...).
    swings : int
        Extrema of δ to pass (default :data:`SWINGS`: the forward and the back swing).
    band : float
        :data:`OMEGA_BAND`.

    Returns
    -------
    dict
        ``transient_stable``: 1.0 (the swings passed, or the run kept synchronism to its end
        after its first extremum or without a swing), 0.0 (the run stopped before passing
        them: ``status`` says why), NaN (undecided: the run ended ``ok`` still moving away,
        before its first extremum);
        ``swing_t_s``: when it was decided, s (the last extremum counted, the stop, or the
        end of the run); ``extrema``: the extrema of δ counted after clearing (up to ``swings``).
    """
    after = t >= t_clear - 1e-9
    tt, w = t[after], omega[after]
    side, count, t_last = 0, 0, math.nan
    for k in range(tt.size):          # a few hundred samples: the decision comes early
        v = w[k]
        new = 1 if v > band else (-1 if v < -band else 0)
        if new == 0 or new == side:
            continue
        if side != 0:
            count += 1
            t_last = float(tt[k])
            if count >= swings:
                return {"transient_stable": 1.0, "swing_t_s": t_last, "extrema": count}
        side = new
    end = float(t[-1]) if t.size else math.nan
    if status != "ok":
        return {"transient_stable": 0.0, "swing_t_s": end, "extrema": count}
    if count >= 1 or side == 0:       # an aperiodic return, or no swing at all (|Δω| in the band)
        return {"transient_stable": 1.0, "swing_t_s": end, "extrema": count}
    return {"transient_stable": math.nan, "swing_t_s": end, "extrema": count}
