"""Performance metrics of a time response, with names a person can read.

Every metric is a float (NaN when undefined; :func:`metric_notes` says why),
listed in :data:`METRIC_LABELS` with a label, a unit and which direction is
better, so that a table can mark the best run of each column
(:func:`best_runs`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

SETTLING_BAND = 0.02
"""Settling band: 2 % of the peak deviation after the last disturbance."""

METRIC_LABELS: dict[str, tuple[str, str, str]] = {
    "itae_omega": ("ITAE of Δω", "pu·s²", "lower"),
    "peak_domega": ("peak |Δω|", "pu", "lower"),
    "peak_ddelta_deg": ("peak |Δδ|", "°", "lower"),
    "overshoot_pct": ("overshoot of δ", "% of final change", "lower"),
    "settling_time_s": ("2 % settling time after the last disturbance", "s", "lower"),
    "zeta_est": ("damping ratio from the response", "–", "higher"),
    "zeta_em_cl": ("EM damping ratio, closed-loop eigenvalues", "–", "higher"),
    "zeta_min_cl": ("smallest damping ratio of all closed-loop modes", "–", "higher"),
    "peak_u": ("peak |applied u|", "input unit", "lower"),
    "peak_u_cmd": ("peak |commanded u|", "input unit", "lower"),
    "time_at_limit_s": ("time at the actuator/controller limit", "s", "lower"),
    "time_at_limit_pct": ("time at the limit", "% of run", "lower"),
    "time_at_exciter_limit_s": ("time at the exciter ceiling", "s", "lower"),
    "time_at_current_limit_s": ("time at the inverter current limit", "s", "lower"),
    "time_at_modulation_limit_s": ("time at the converter voltage limit (M2 = M_max)", "s", "lower"),
    "peak_chopper": ("peak DC chopper power", "pu", "lower"),
}
"""Metric key -> (human label, unit, ``"lower"`` or ``"higher"`` is better)."""


def _peaks(x: np.ndarray) -> np.ndarray:
    """Indices of the local maxima of ``x``."""
    return np.nonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]))[0] + 1


GROWTH_MIN_CROSSINGS = 4
"""Sign changes of Δω the last half of a run needs (two full cycles) before its peaks are
compared: over a shorter window a decaying swing can peak later than it did before."""


def growing(t: np.ndarray, x: np.ndarray) -> bool:
    """True when the response ``x`` is still growing at the end of the run.

    An oscillating ``x`` grows when its largest |x| in the last quarter of the
    run exceeds that of the quarter before by 2 %, judged only when the last
    half holds at least :data:`GROWTH_MIN_CROSSINGS` sign changes (two
    cycles): a run shorter than that says nothing (a 2 s run of a 2.5 s swing
    peaks where it peaks). A non-oscillating ``x`` (no sign change at all)
    grows when |x| rises monotonically through the last half.

    Parameters
    ----------
    t, x : ndarray, shape (n,)
        A response (e.g. Δω, which returns to 0 in steady state).
    """
    if t.size < 8:
        return False
    T = t[-1] - t[0]
    last = np.abs(x[t >= t[-1] - 0.25 * T])
    prev = np.abs(x[(t >= t[-1] - 0.5 * T) & (t < t[-1] - 0.25 * T)])
    if not prev.size or not last.size:
        return False
    a, b = float(last.max()), float(prev.max())
    if not (a > 1.02 * b and a > 1e-12):
        return False
    sign = np.signbit(x[t >= t[-1] - 0.5 * T])
    if np.count_nonzero(sign[1:] != sign[:-1]) >= GROWTH_MIN_CROSSINGS:
        return True
    half = np.abs(x[t >= t[-1] - 0.5 * T])
    no_swing = not np.any(np.signbit(x[1:]) != np.signbit(x[:-1]))
    return bool(no_swing and np.all(np.diff(half) >= 0.0))


def settling_time(t: np.ndarray, x: np.ndarray, band: float = SETTLING_BAND) -> tuple[float, str]:
    """Time (from ``t[0]``) after which ``x`` stays within ``band`` x its peak deviation from its final value.

    The final value is the mean of the last quarter of the window. When the
    run ends before the envelope is inside the band but its peaks decay
    exponentially (a log-linear fit of the peaks of |x - x_final| with a
    negative slope), the envelope is extrapolated and the note says so;
    otherwise the time is inf.

    Returns
    -------
    (float, str)
        Settling time, s, and a note ("" when measured in the window).
    """
    x_final = float(np.mean(x[t >= t[-1] - 0.25 * (t[-1] - t[0])]))
    dev = np.abs(x - x_final)
    peak = float(dev.max()) if dev.size else 0.0
    if peak == 0.0:
        return 0.0, ""
    lim = band * peak
    outside = np.nonzero(dev > lim)[0]
    if outside.size == 0:
        return 0.0, ""
    k = int(outside[-1])
    if k < t.size - 1 - max(2, t.size // 20):
        return float(t[k + 1] - t[0]), ""
    pk = _peaks(dev)
    pk = pk[dev[pk] > 0.1 * lim]
    if pk.size >= 3:
        b, a = np.polyfit(t[pk], np.log(dev[pk]), 1)
        if b < 0:
            ts = (math.log(lim) - a) / b
            return float(max(ts, t[k]) - t[0]), "extrapolated from the decaying envelope beyond the run"
    return math.inf, "not settled within the run"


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


def _overshoot(t: np.ndarray, delta: np.ndarray) -> float:
    """δ beyond its final value, % of the final change; NaN when there is no net change."""
    d0 = float(delta[0])
    d_final = float(np.mean(delta[t >= t[-1] - 1.0]))
    change = d_final - d0
    peak_dev = float(np.max(np.abs(delta - d0)))
    if abs(change) > 1e-9 and abs(change) >= 0.1 * peak_dev:
        beyond = (delta - d_final) * math.copysign(1.0, change)
        return max(0.0, float(beyond.max())) / abs(change) * 100.0
    return math.nan


def _limit_metrics(t: np.ndarray, u: np.ndarray | None, u_cmd: np.ndarray | None) -> dict[str, float]:
    if u is None or not u.size:
        return {"peak_u": 0.0, "peak_u_cmd": 0.0, "time_at_limit_s": 0.0, "time_at_limit_pct": 0.0}
    uc = u if u_cmd is None else u_cmd
    clipped = np.abs(uc - u) > 1e-9 * max(1.0, float(np.max(np.abs(uc))))
    dt = np.diff(t, append=t[-1])
    t_lim = float(np.sum(dt[clipped]))
    span = float(t[-1] - t[0]) or 1.0
    return {"peak_u": float(np.max(np.abs(u))), "peak_u_cmd": float(np.max(np.abs(uc))),
            "time_at_limit_s": t_lim, "time_at_limit_pct": 100.0 * t_lim / span}


def response_metrics(t: np.ndarray, delta: np.ndarray, omega: np.ndarray, u: np.ndarray | None,
                     t_last_event: float = 0.0, *, u_cmd: np.ndarray | None = None
                     ) -> dict[str, float]:
    """Metrics of one run (keys and meaning in :data:`METRIC_LABELS`).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time, s.
    delta, omega : ndarray, shape (n,)
        Rotor angle (rad) and speed deviation Δω (pu).
    u : ndarray or None, shape (n,)
        Applied control increment (input units), or None without a controller.
    t_last_event : float
        Time of the last disturbance; settling time and the damping estimate
        use what follows.
    u_cmd : ndarray, optional, shape (n,)
        Commanded increment; where it differs from ``u`` the actuator or the
        controller's own limit was hit (time at limit).

    Returns
    -------
    dict of float
        ``overshoot_pct`` (NaN when the final change of δ is under 10 % of its
        peak deviation), ``peak_ddelta_deg``, ``peak_domega``,
        ``settling_time_s`` (of δ, after the last event; inf if not settled),
        ``itae_omega`` (∫ t |Δω| dt), ``zeta_est`` (log decrement of Δω after
        the last event), ``peak_u``, ``peak_u_cmd``, ``time_at_limit_s``,
        ``time_at_limit_pct``.
    """
    after = t >= t_last_event
    ts, _ = settling_time(t[after], delta[after])
    out = {
        "overshoot_pct": _overshoot(t, delta),
        "peak_ddelta_deg": float(np.degrees(np.max(np.abs(delta - delta[0])))),
        "peak_domega": float(np.max(np.abs(omega))),
        "settling_time_s": ts,
        "itae_omega": float(np.trapezoid(t * np.abs(omega), t)),
        "zeta_est": damping_from_peaks(t[after], omega[after]),
    }
    out.update(_limit_metrics(t, u, u_cmd))
    return out


def metric_notes(t: np.ndarray, delta: np.ndarray, metrics: Mapping[str, float],
                 t_last_event: float = 0.0) -> dict[str, str]:
    """Why a metric is NaN, inf or estimated: key -> sentence (only the metrics that need one)."""
    notes: dict[str, str] = {}
    if math.isnan(metrics.get("overshoot_pct", 0.0)):
        notes["overshoot_pct"] = ("undefined: δ ends where it started (no net change to overshoot), "
                                  "see peak |Δδ| instead")
    after = t >= t_last_event
    _, why = settling_time(t[after], delta[after])
    if why:
        notes["settling_time_s"] = why
    if math.isnan(metrics.get("zeta_est", 0.0)):
        notes["zeta_est"] = "fewer than two clear peaks of Δω after the last disturbance"
    if math.isnan(metrics.get("zeta_em_cl", 0.0)):
        notes["zeta_em_cl"] = "the controller is not linear time-invariant (no closed-loop eigenvalues)"
    return notes


def best_runs(table: Mapping[str, Mapping[str, float]]) -> dict[str, str]:
    """The best run of each metric column, by the direction in :data:`METRIC_LABELS`.

    Parameters
    ----------
    table : mapping run label -> metrics
        Runs that did not finish should be left out (or carry NaN).

    Returns
    -------
    dict
        Metric key -> run label (metrics where no run has a finite value are absent).
    """
    best: dict[str, str] = {}
    for key, (_, _, better) in METRIC_LABELS.items():
        vals = [(v[key], lab) for lab, v in table.items()
                if key in v and isinstance(v[key], (int, float)) and math.isfinite(v[key])]
        if vals:
            pick = min(vals) if better == "lower" else max(vals)
            best[key] = pick[1]
    return best


__all__ = ["METRIC_LABELS", "SETTLING_BAND", "best_runs", "damping_from_peaks", "growing",
           "metric_notes", "response_metrics", "settling_time"]
