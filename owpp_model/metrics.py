"""Performance metrics of a time response."""

from __future__ import annotations

import math

import numpy as np


def _settling_time(t: np.ndarray, x: np.ndarray, band: float) -> float:
    """Last time |x - x_final| exceeds ``band`` x its peak deviation; inf if still outside at the end."""
    x_final = float(np.mean(x[t >= t[-1] - 1.0]))
    dev = np.abs(x - x_final)
    peak = float(dev.max())
    if peak == 0.0:
        return 0.0
    outside = np.nonzero(dev > band * peak)[0]
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k >= t.size - 1 - max(1, t.size // 50):
        return math.inf
    return float(t[k + 1])


def damping_from_peaks(t: np.ndarray, x: np.ndarray) -> float:
    """Damping ratio estimated from successive positive peaks (logarithmic decrement).

    Parameters
    ----------
    t, x : ndarray, shape (n,)
        A free oscillation (the response after the last disturbance).

    Returns
    -------
    float
        ζ = Λ / sqrt(4π² + Λ²), Λ the mean log ratio of successive peaks; NaN if
        fewer than two clear peaks exist. Negative for a growing oscillation.
    """
    x = x - np.mean(x)
    k = np.nonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0))[0] + 1
    if k.size:
        k = k[x[k] > 0.05 * np.max(np.abs(x))]
    if k.size < 2:
        return math.nan
    lam = float(np.mean(np.log(x[k[:-1]] / x[k[1:]])))
    return lam / math.sqrt(4 * math.pi**2 + lam**2)


def response_metrics(t: np.ndarray, delta: np.ndarray, omega: np.ndarray, u: np.ndarray | None,
                     t_last_event: float = 0.0) -> dict[str, float]:
    """Metrics of one run.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time, s.
    delta, omega : ndarray, shape (n,)
        Rotor angle (rad) and speed deviation Δω (pu).
    u : ndarray or None, shape (n,)
        Control signal (input units), or None without a controller.
    t_last_event : float
        Time of the last disturbance; the damping estimate uses what follows.

    Returns
    -------
    dict
        ``overshoot_pct`` (δ beyond its final value, % of the final change; NaN
        when the final change is under 10 % of the peak deviation, i.e. δ
        returns near its start and an overshoot is not defined),
        ``peak_ddelta_deg`` (max |δ - δ(0)|, degrees), ``peak_domega`` (max |Δω|, pu),
        ``settling_time_s`` (2 % band of the peak deviation of δ; inf if not
        settled), ``itae_omega`` (∫ t |Δω| dt, pu·s²), ``zeta_est`` (log
        decrement of Δω after the last event), ``peak_u`` (max |u|).
    """
    d0 = float(delta[0])
    d_final = float(np.mean(delta[t >= t[-1] - 1.0]))
    change = d_final - d0
    peak_dev = float(np.max(np.abs(delta - d0)))
    if abs(change) > 1e-9 and abs(change) >= 0.1 * peak_dev:
        beyond = (delta - d_final) * math.copysign(1.0, change)
        overshoot = max(0.0, float(beyond.max())) / abs(change) * 100.0
    else:
        overshoot = math.nan
    after = t >= t_last_event
    return {
        "overshoot_pct": overshoot,
        "peak_ddelta_deg": float(np.degrees(peak_dev)),
        "peak_domega": float(np.max(np.abs(omega))),
        "settling_time_s": _settling_time(t, delta, 0.02),
        "itae_omega": float(np.trapezoid(t * np.abs(omega), t)),
        "zeta_est": damping_from_peaks(t[after], omega[after]),
        "peak_u": float(np.max(np.abs(u))) if u is not None and u.size else 0.0,
    }
