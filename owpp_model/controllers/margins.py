"""Gain, phase and delay margins of a damping loop, broken at the actuator, in the loop that runs.

The loop is the sampled, delayed one of :mod:`owpp_model.controllers.sampled_loop`.
Broken at the actuator, the signal that goes round it is the command: a unit
command ``u`` held over a sample moves the plant, is measured (one sample late for
the feed-through ``d``), delayed ``n`` samples and filtered by the controller,

    L(z) = H_d(z) z^(-n) G(z),    G(z) = c (zI - Phi)^(-1) Gamma + d z^(-1),

and the loop closes with ``u = L u`` (the damping controllers are written in
positive feedback, ``u = H y``). In the usual negative-feedback convention the
loop transfer is ``-L``; the margins are those of ``-L(e^{jωTs})``, 0 < ω < π/Ts:

* **gain margins** (dB): how far the controller's gain can be raised (``gm_up``) or
  lowered (``gm_down``, negative dB) before the closed loop is unstable — found on
  the closed loop's eigenvalues (the gain scanned, then bisected), so they hold
  whether or not the open loop is stable (here it often is not: the EM mode of the
  plant is unstable at both Table 1 points). ``inf`` (``-inf``) when no gain up to
  ×100 (down to ×0) destabilises it;
* **phase margin** (degrees) at each gain crossover ``|L| = 1``: the classical
  ``180° + ∠(-L)`` wrapped to [-180°, 180°); the one smallest in magnitude is
  reported. Its magnitude is the smallest phase change, lead or lag, that
  destabilises the loop. With an unstable open loop (the EM mode of the plant is
  unstable at both Table 1 points) a stable closed loop encircles -1 and the
  classical margin is negative: then a phase *lead* of that size destabilises it;
* **delay margin** (s): the smallest extra delay that destabilises the loop,
  ``min_i φ_i / ω_i`` over the crossovers, ``φ_i`` the phase lag in [0°, 360°) that
  turns ``-L(e^{jω_i Ts})`` onto -1 (a pure delay turns the Nyquist curve by
  ``-ω τ`` at each frequency and leaves its magnitude).

A design is judged against :data:`MARGIN_FLOOR` (gain margin ±6 dB, phase margin
30°, delay margin 50 ms: textbook floors for a robust loop, e.g. Skogestad &
Postlethwaite 2005, sec. 2.4; the delay floor covers a wide-area link's jitter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.linear import LinearModel
from .sampled_loop import delay_samples, sampled_loop_matrix, zoh

__all__ = ["MARGIN_FLOOR", "LoopMargins", "loop_margins", "open_loop_response"]

MARGIN_FLOOR = {"gain_db": 6.0, "phase_deg": 30.0, "delay_s": 0.05}
"""The margins a robust damping loop should have (module docstring)."""

GAIN_SCAN = np.logspace(-3, 2, 61)
"""Gain multiples scanned for the gain margins (×0.001 … ×100)."""


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one damping loop (module docstring).

    Attributes
    ----------
    gm_up_db, gm_down_db : float
        Gain margins, dB (``gm_down_db`` ≤ 0; ``inf``/``-inf`` where none was found).
    pm_deg : float
        Classical phase margin, degrees, at the crossover where it is smallest in
        magnitude (``inf`` without a gain crossover; negative is possible with a stable
        loop when the open loop is unstable: module docstring).
    crossover_rad_s : float
        The gain crossover of ``pm_deg``, rad/s (NaN without one).
    dm_s : float
        Delay margin, s (``inf`` without a crossover; 0 when the loop is unstable).
    stable : bool
        The closed loop at the design gain is stable.
    missed : tuple of str
        The floors of :data:`MARGIN_FLOOR` this loop misses, as sentences.
    """

    gm_up_db: float
    gm_down_db: float
    pm_deg: float
    crossover_rad_s: float
    dm_s: float
    stable: bool
    missed: tuple[str, ...]


def _plant(lin: LinearModel, ctrl):
    i, j = lin.input_index(ctrl.input), lin.output_index(ctrl.output)
    Phi, Gamma = zoh(lin.A, lin.B[:, [i]], ctrl.Ts)
    return Phi, Gamma, lin.C[[j], :], float(lin.D[j, i])


def open_loop_response(lin: LinearModel, ctrl, w: np.ndarray) -> np.ndarray:
    """``L(e^{jωTs})`` of the loop broken at the actuator (module docstring), shape of ``w``.

    Parameters
    ----------
    lin : LinearModel
    ctrl : LeadLagController or PSSController
    w : ndarray
        Frequencies, rad/s, in (0, π/Ts).

    Returns
    -------
    ndarray, complex
        The positive-feedback loop gain (``-L`` is the negative-feedback convention's).
    """
    return _response(_plant(lin, ctrl), ctrl)(np.asarray(w, float))


def _response(plant, ctrl):
    """``w -> L(e^{jωTs})`` for one loop, its matrices computed once."""
    Phi, Gamma, c, d = plant
    Ad, Bd, Cd, Dd = ctrl.discrete_ss()
    nd = delay_samples(float(getattr(ctrl, "Td", 0.0)), ctrl.Ts)
    n, m = Phi.shape[0], Ad.shape[0]

    def L(w: np.ndarray) -> np.ndarray:
        z = np.exp(1j * w.ravel() * ctrl.Ts)
        G = (c @ np.linalg.solve(z[:, None, None] * np.eye(n) - Phi, Gamma))[:, 0, 0] + d / z
        H = Dd + (Cd @ np.linalg.solve(z[:, None, None] * np.eye(m) - Ad, Bd[:, None]))[:, 0]
        return (H * z ** (-nd) * G).reshape(w.shape)

    return L


def _radius(g: float, nd: int, parts) -> float:
    Phi, Gamma, c, d, Ad, Bd, Cd, Dd = parts
    M = sampled_loop_matrix(Phi, Gamma, c, d, Ad, Bd, g * Cd, g * Dd, nd)
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _edge(f, a: float, b: float) -> float:
    """The gain multiple between ``a`` (f True) and ``b`` (f False) where f changes, by bisection."""
    for _ in range(24):
        mid = math.sqrt(a * b) if a > 0 and b > 0 else 0.5 * (a + b)   # geometric: gains in dB
        if f(mid):
            a = mid
        else:
            b = mid
    return 0.5 * (a + b)


def loop_margins(lin: LinearModel, ctrl) -> LoopMargins:
    """Gain, phase and delay margins of a lead-lag or PSS loop (module docstring).

    Parameters
    ----------
    lin : LinearModel
    ctrl : LeadLagController or PSSController

    Returns
    -------
    LoopMargins

    Examples
    --------
    >>> from owpp_model import solve_operating_point, linearize, SystemParams, OperatingConditions
    >>> from owpp_model.controllers.pss import design_pss
    >>> lin = linearize(solve_operating_point(SystemParams(), OperatingConditions()))
    >>> m = loop_margins(lin, design_pss(lin, "omega", 0.15))
    >>> m.stable and m.gm_up_db > 6
    True
    """
    Phi, Gamma, c, d = _plant(lin, ctrl)
    Ad, Bd, Cd, Dd = ctrl.discrete_ss()
    nd = delay_samples(float(getattr(ctrl, "Td", 0.0)), ctrl.Ts)
    parts = (Phi, Gamma, c, d, Ad, Bd, Cd, Dd)

    def stable(g: float) -> bool:
        return _radius(g, nd, parts) < 1.0

    ok_nominal = stable(1.0)
    gm_up = gm_down = math.nan
    if ok_nominal:
        stack = sampled_loop_matrix(Phi, Gamma, c, d, Ad, Bd, GAIN_SCAN[:, None] * Cd,
                                    GAIN_SCAN * Dd, nd)
        ok = np.max(np.abs(np.linalg.eigvals(stack)), axis=-1) < 1.0
        bad_up = np.flatnonzero((GAIN_SCAN > 1.0) & ~ok)
        if bad_up.size:
            k = bad_up[0]
            gm_up = _edge(stable, max(1.0, GAIN_SCAN[k - 1]), GAIN_SCAN[k])
        else:
            gm_up = math.inf
        bad_down = np.flatnonzero((GAIN_SCAN < 1.0) & ~ok)
        if bad_down.size:
            k = bad_down[-1]
            gm_down = _edge(stable, min(1.0, GAIN_SCAN[k + 1]), GAIN_SCAN[k])
        elif stable(0.0):
            gm_down = 0.0
        else:
            gm_down = _edge(stable, GAIN_SCAN[0], 0.0)
    up_db = 20 * math.log10(gm_up) if gm_up > 0 else math.nan
    down_db = -math.inf if gm_down == 0.0 else (20 * math.log10(gm_down) if gm_down > 0 else math.nan)

    L = _response((Phi, Gamma, c, d), ctrl)
    w = np.logspace(-2, math.log10(0.999 * math.pi / ctrl.Ts), 2000)
    mag = np.abs(L(w)) - 1.0
    pms, dms, wcs = [], [], []
    for k in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        a, b = w[k], w[k + 1]
        for _ in range(24):
            mid = math.sqrt(a * b)
            if np.sign(abs(L(np.array([mid]))[0]) - 1.0) == np.sign(mag[k]):
                a = mid
            else:
                b = mid
        wc = math.sqrt(a * b)
        theta = math.degrees(np.angle(-L(np.array([wc]))[0]))
        pms.append((theta + 360.0) % 360.0 - 180.0)        # 180° + ∠(-L), in [-180°, 180°)
        wcs.append(wc)
        dms.append(math.radians((theta + 180.0) % 360.0) / wc)   # the lag that reaches -1
    if pms:
        i = int(np.argmin(np.abs(pms)))
        pm, wc = pms[i], wcs[i]
        dm = min(dms) if ok_nominal else 0.0
    else:
        pm, wc, dm = math.inf, math.nan, (math.inf if ok_nominal else 0.0)
    missed = _missed(ok_nominal, up_db, down_db, pm, dm)
    return LoopMargins(up_db, down_db, pm, wc, dm, ok_nominal, missed)


def _missed(stable: bool, up_db: float, down_db: float, pm: float, dm: float) -> tuple[str, ...]:
    """Sentences for the floors of :data:`MARGIN_FLOOR` that are missed."""
    if not stable:
        return ("the sampled closed loop is unstable: it has no margins",)
    f = MARGIN_FLOOR
    out = []
    if not up_db >= f["gain_db"]:
        out.append(f"gain margin +{up_db:.1f} dB is below the floor of +{f['gain_db']:g} dB")
    if not down_db <= -f["gain_db"]:
        out.append(f"gain reduction margin {down_db:.1f} dB is short of the floor of "
                   f"-{f['gain_db']:g} dB")
    if not abs(pm) >= f["phase_deg"]:
        out.append(f"phase margin {pm:.0f}° is within ±{f['phase_deg']:g}° of instability")
    if not dm >= f["delay_s"]:
        out.append(f"delay margin {dm * 1e3:.0f} ms is below the floor of {f['delay_s'] * 1e3:g} ms")
    return tuple(out)
