"""Lead-lag tuning by optimisation: maximise the smallest closed-loop damping of all modes.

The controller is ``K sTw/(1+sTw) prod_i (1+sT1_i)/(1+sT2_i)`` with one to
three stages, each a lead (T1 > T2) or a lag (T1 < T2). Each stage is
parametrised by its ratio ``alpha = T1/T2`` and centre frequency
``wc = 1/sqrt(T1 T2)``, both on a log scale; the gain by ``log |K|`` with its
sign fixed per start. Nelder-Mead (scipy.optimize) maximises

    min over operating points and over all closed-loop modes of  zeta = -Re λ / |λ|

with the controller, unlimited, in the sampled, delayed loop of each linear model as it
runs (:mod:`owpp_model.controllers.sampled_loop`; one point: a local design; several: a
robust one), subject to

* an effort bound: the peak gain ``max_ω |H(jω)|`` on 0.05–200 rad/s at most
  ``gain_max`` (default :func:`default_gain_max`), as a penalty;
* time constants inside [T_MIN, T_MAX] (the parameters are clipped there).

Starts: the residue design (or the given controller) with 1, 2 and 3 stages
sharing its phase, and the same with the opposite gain sign; the best result
wins, fewer stages on a tie (within 1e-3). docs/control.md has the reasoning.
"""

from __future__ import annotations

import cmath
import math
import time

import numpy as np
from scipy.optimize import minimize

from ...analysis.eigen import damping_ratio
from ...model.linear import LinearModel
from ..sampled_loop import default_delay, delay_samples, s_plane, sampled_loop_matrix, tustin, zoh
from .controller import (
    LeadLagController,
    describe_loop,
    em_residue,
    loop_lag,
    pair_matrices,
    series_ss,
)

T_MIN, T_MAX = 0.01, 5.0
"""Range of the stage time constants, s (faster than 10 ms is beyond Ts; slower than
5 s acts on the washout's band rather than on the 0.3–0.8 Hz EM mode)."""
ALPHA_MAX = 20.0
"""Largest lead or lag ratio of one stage (T1/T2 or T2/T1): about ±65° per stage."""
Y_REF: dict[str, float] = {"delta": 0.01, "omega": 1e-4, "Pe": 0.01, "Vt": 0.004, "Vm": 0.004,
                           "V1": 0.004, "Vdc": 0.004, "Phvdc": 0.01, "Qhvdc": 0.01}
"""Output deviation that may drive a controller to its limit (rad or pu): a small
disturbance's size (δ 0.6°, Δω 0.005 Hz at 50 Hz, 0.4 % voltage, 1 % power)."""
SCREEN_ALPHAS = {1: (0.1, 0.3, 1.0, 3.0, 10.0), 2: (0.3, 1.0, 3.0), 3: (0.5, 2.0)}
"""Stage ratios T1/T2 of the coarse screen for 1, 2 and 3 identical stages (lags and leads)."""
EFFORT_WEIGHT = 1e-3
"""With a damping cap: cost per unit of peak gain / gain_max (prefers less gain; small, so that
a unit of damping below the cap is worth a thousand times more)."""
CAP_MARGIN = 0.005
"""The optimiser aims at ``zeta_cap + CAP_MARGIN`` so that its result reaches ``zeta_cap``."""
W_GRID = np.logspace(math.log10(0.05), math.log10(200.0), 60)


class TuningError(ValueError):
    """Bad arguments to the optimiser (no operating points, a target outside (0, 1), ...)."""


def default_gain_max(output: str, u_min: float, u_max: float) -> float:
    """Peak-gain bound: ``min(|u_min|, u_max) / Y_REF[output]`` (input unit per output unit)."""
    return min(-u_min, u_max) / Y_REF.get(output, 0.01)


def _unpack(p: np.ndarray, sign: float, n: int) -> tuple[float, tuple[tuple[float, float], ...]]:
    K = sign * math.exp(min(p[0], 30.0))
    st = []
    la = math.log(ALPHA_MAX)
    for i in range(n):
        a = math.exp(min(max(p[1 + 2 * i], -la), la))
        wc = math.exp(min(max(p[2 + 2 * i], -5.0), 7.0))   # 0.007 ... 1100 rad/s
        T2 = min(max(1.0 / (wc * math.sqrt(a)), T_MIN), T_MAX)
        T1 = min(max(a * T2, T_MIN), T_MAX)
        st.append((T1, T2))
    return K, tuple(st)


def at_bounds(K: float, stages: tuple[tuple[float, float], ...], Tw: float, gain_max: float
              ) -> list[str]:
    """A sentence for each parameter of a design that sits on a bound of the optimiser.

    Examples
    --------
    >>> at_bounds(1.0, ((1.0, 0.05),), 10.0, 100.0)
    ['stage 1: lead ratio T1/T2 = 20.0, the maximum']
    """
    out = []
    for i, (T1, T2) in enumerate(stages, start=1):
        r = max(T1 / T2, T2 / T1)
        if r >= ALPHA_MAX * (1 - 1e-3):
            kind = "lead ratio T1/T2" if T1 > T2 else "lag ratio T2/T1"
            out.append(f"stage {i}: {kind} = {r:.1f}, the maximum")
        for name, T in (("T1", T1), ("T2", T2)):
            if T <= T_MIN * (1 + 1e-6) or T >= T_MAX * (1 - 1e-6):
                which = "lower" if T <= T_MIN * (1 + 1e-6) else "upper"
                out.append(f"stage {i}: {name} = {T:.3g} s, the {which} bound")
    g = peak_gain(K, stages, Tw)
    if g >= 0.98 * gain_max:
        out.append(f"peak gain {g:.3g} of the bound {gain_max:.3g}")
    return out


def peak_gain(K: float, stages: tuple[tuple[float, float], ...], Tw: float) -> float:
    """max |H(jω)| over :data:`W_GRID` (input unit per output unit)."""
    s = 1j * W_GRID
    h = K * s * Tw / (1 + s * Tw)
    for T1, T2 in stages:
        h = h * (1 + s * T1) / (1 + s * T2)
    return float(np.max(np.abs(h)))


ROBUST_GAINS = (0.5, 2.0)
"""Gain multiples the optimised loop should survive: a ±6 dB gain margin (the margin floor,
:mod:`owpp_model.controllers.margins`)."""
ROBUST_DELAY_S = 0.05
"""Extra measurement delay the optimised loop should survive: the 50 ms delay-margin floor."""
ROBUST_WEIGHT = 0.2
"""Cost per unit of negative ζ_min of a robustness variant (a loop at ROBUST_GAINS or with
ROBUST_DELAY_S more delay that is unstable)."""


class _Problem:
    """The objective over a set of linear models for one pair: their sampled, delayed loops."""

    def __init__(self, lins: list[LinearModel], input: str, output: str, Tw: float, gain_max: float,
                 cap: float = math.inf, *, Ts: float = 0.01, Td: float = 0.0, robust: bool = True):
        self.plants = []
        for lin in lins:
            A, b, c, d = pair_matrices(lin, input, output)
            Phi, Gamma = zoh(A, b, Ts)
            self.plants.append((Phi, Gamma, c, d))
        self.Tw, self.gain_max, self.cap, self.Ts = Tw, gain_max, cap, Ts
        self.nd = delay_samples(Td, Ts)
        self.nd_robust = self.nd + delay_samples(ROBUST_DELAY_S, Ts)
        self.robust = robust
        self.n_eval = 0

    def _variants(self) -> list[tuple[float, int]]:
        """(gain multiple, delay samples) of the nominal loop, then of the robustness variants."""
        v = [(1.0, self.nd)]
        if self.robust:
            v += [(g, self.nd) for g in ROBUST_GAINS] + [(1.0, self.nd_robust)]
        return v

    def zetas(self, stages: tuple, gains: np.ndarray) -> np.ndarray:
        """ζ_min over all points and modes of each variant (:meth:`_variants`) at each signed gain,
        shape (V, G); -1 where a loop cannot be built."""
        Ad, Bd, Cd, Dd = tustin(*series_ss(stages, self.Tw, 1.0), self.Ts)
        var = self._variants()
        z = np.full((len(var), len(gains)), np.inf)
        for Phi, Gamma, c, d in self.plants:
            for i, (g, nd) in enumerate(var):
                M = np.stack([sampled_loop_matrix(Phi, Gamma, c, d, Ad, Bd, g * K * Cd, g * K * Dd, nd)
                              for K in gains])
                try:
                    mu = np.linalg.eigvals(M)
                except np.linalg.LinAlgError:
                    z[i] = -1.0
                    continue
                z[i] = np.minimum(z[i], damping_ratio(s_plane(mu, self.Ts)).min(axis=-1))
        return z

    def zeta_min(self, K: float, stages: tuple) -> float:
        """Smallest damping ratio over all points and all modes of the nominal sampled loop."""
        return float(self.zetas(stages, np.array([K]))[0, 0])

    def cost_gains(self, stages: tuple, gains: np.ndarray) -> list[float]:
        """:meth:`cost` of one stage shape at several signed gains (one batched eigvals per variant)."""
        self.n_eval += len(gains)
        g1 = peak_gain(1.0, stages, self.Tw)
        z = self.zetas(stages, np.asarray(gains, float))
        return [self._score(z[:, k], g1 * abs(K)) for k, K in enumerate(gains)]

    def _score(self, z: np.ndarray, g: float) -> float:
        """Cost of the variants' smallest dampings ``z`` (nominal first) at peak gain ``g``:
        -min(z_nominal, cap), plus the robustness and effort penalties."""
        pen = 0.0 if g <= self.gain_max else 1.0 + 10.0 * math.log(g / self.gain_max)
        pen += ROBUST_WEIGHT * float(np.sum(np.maximum(0.0, -z[1:])))
        if math.isinf(self.cap):
            return -float(z[0]) + pen
        return -min(float(z[0]), self.cap) + EFFORT_WEIGHT * g / self.gain_max + pen

    def cost(self, p: np.ndarray, sign: float, n: int) -> float:
        self.n_eval += 1
        K, st = _unpack(p, sign, n)
        return self._score(self.zetas(st, np.array([K]))[:, 0], peak_gain(K, st, self.Tw))


def _stage_phase(lam: complex, R: complex, Tw: float, sign: float, n: int) -> tuple[float, float]:
    """(alpha, wc) of n identical stages giving ``sign R H(λ)`` the phase 180° (clipped to ALPHA_MAX)."""
    wash = lam * Tw / (1 + lam * Tw)
    phi = math.pi - cmath.phase(R) - cmath.phase(wash) - (0.0 if sign > 0 else math.pi)
    phi = (phi + math.pi) % (2 * math.pi) - math.pi
    smax = (ALPHA_MAX - 1) / (ALPHA_MAX + 1)
    sn = max(-smax, min(smax, math.sin(max(-1.5, min(1.5, phi / n)))))
    return (1 + sn) / (1 - sn), abs(lam)


def _screen(prob: _Problem, lam: complex, R: complex, stage_counts=(1, 2, 3), alphas=None,
            n_gains: int = 6) -> list[tuple[float, float, int, np.ndarray]]:
    """(cost, sign, n, p) of the coarse grid (see :func:`_starts`)."""
    alphas = SCREEN_ALPHAS if alphas is None else alphas
    cands = []
    gains = prob.gain_max * np.logspace(-3, -0.05, n_gains)
    for sg in (1.0, -1.0):
        for n in stage_counts:
            shapes = {_stage_phase(lam, R, prob.Tw, sg, n)}
            shapes |= {(a, f * abs(lam)) for a in alphas.get(n, ()) for f in (0.5, 1.0, 2.0)}
            for a, wc in shapes:
                p = np.array([0.0] + [math.log(a), math.log(wc)] * n)
                _, st = _unpack(p, sg, n)
                for K, cost in zip(gains, prob.cost_gains(st, sg * gains), strict=True):
                    pk = p.copy()
                    pk[0] = math.log(K)
                    cands.append((cost, sg, n, pk))
    return cands


def screen_lead_lag(lin: LinearModel, input: str, output: str, *, Tw: float = 10.0,
                    u_min: float = -0.1, u_max: float = 0.1, gain_max: float | None = None,
                    Ts: float = 0.01, Td: float | None = None) -> float:
    """A quick estimate of the smallest damping a lead-lag can give this pair's sampled loop.

    The best of a small grid (both signs, one or two stages with the residue
    phase, six gains up to the bound): 24 sampled-loop eigenvalue
    evaluations, a few ms. ``Td`` defaults to the pair's
    :func:`~owpp_model.controllers.sampled_loop.default_delay`.
    ValueError for a zero-residue pair.
    """
    lam, R = em_residue(lin, input, output)
    Td = default_delay(input, output) if Td is None else float(Td)
    gmax = default_gain_max(output, u_min, u_max) if gain_max is None else float(gain_max)
    prob = _Problem([lin], input, output, Tw, gmax, Ts=Ts, Td=Td, robust=False)
    return -min(c[0] for c in _screen(prob, lam, R * loop_lag(lam, Ts, Td), (1, 2), {}))


def _starts(prob: _Problem, lam: complex, R: complex, start: LeadLagController | None,
            n_best: int = 3) -> list[tuple[float, int, np.ndarray]]:
    """The ``n_best`` best (sign, n, p0) of a coarse screen.

    Screened: both gain signs x 1..3 identical stages x (the residue phase for
    that sign and the ratios of :data:`SCREEN_ALPHAS` at 0.5, 1 and 2 |λ|) x six
    gains from gain_max/1000 to 0.9 gain_max; plus ``start``.
    """
    cands = _screen(prob, lam, R)
    if start is not None and start.K != 0:
        st = start.stage_list
        p = np.array([math.log(abs(start.K))]
                     + [v for T1, T2 in st for v in (math.log(T1 / T2), -0.5 * math.log(T1 * T2))])
        sg = math.copysign(1.0, start.K)
        cands.append((prob.cost(p, sg, len(st)), sg, len(st), p))
    cands.sort(key=lambda c: c[0])
    return [(sg, n, p) for _, sg, n, p in cands[:n_best]]


def tune_lead_lag(lins: LinearModel | list[LinearModel], input: str, output: str, *,
                  zeta: float = 0.15, Tw: float = 10.0, u_min: float | None = None,
                  u_max: float = 0.1, Ts: float = 0.01, gain_max: float | None = None,
                  start: LeadLagController | None = None, max_evals: int = 400,
                  zeta_cap: float | None = None, Td: float | None = None,
                  robust: bool = True) -> LeadLagController:
    """Optimise a lead-lag for one pair at one or several operating points.

    Parameters
    ----------
    lins : LinearModel or list of LinearModel
        One point (local design) or several (robust design: the worst point counts).
    input, output : str
    zeta : float
        Target of the smallest damping ratio (for ``design["reached"]``), in (0, 1).
    Tw : float
        Washout time constant, s (fixed).
    u_min, u_max : float
        Output limits, input units (``u_min`` default ``-u_max``).
    Ts : float
        Sample period, s.
    gain_max : float, optional
        Bound on ``max |H(jω)|``; default :func:`default_gain_max`.
    start : LeadLagController, optional
        Start (its gain and sign); the residue design of the first point otherwise.
    max_evals : int
        Objective evaluations per start.
    zeta_cap : float, optional
        Damping beyond which more is not wanted: the optimiser maximises
        ``min(zeta_min, zeta_cap + CAP_MARGIN)`` minus ``EFFORT_WEIGHT`` x peak
        gain / gain_max, i.e. it reaches the cap with the least gain
        (``design_lead_lag`` uses the target). None (default): maximise
        ``zeta_min`` itself.
    Td : float, optional
        Measurement delay, s (default the pair's
        :func:`~owpp_model.controllers.sampled_loop.default_delay`).
    robust : bool
        After the nominal optimisation, a second one from its result that also penalises
        a sampled loop that does not survive the margin floor's gain change
        (:data:`ROBUST_GAINS`) or extra delay (:data:`ROBUST_DELAY_S`), by
        :data:`ROBUST_WEIGHT` per unit of their negative ζ_min; its result is kept when it
        costs less and the nominal loop stays stable (``design["robust_stage"]``: True
        kept, False not kept, None not run; kept means only that the penalised cost went
        down: ``design["robust_variants_stable"]`` says whether the design survives all
        three variants at every point, and ``design["margins"]`` gives its margins).
        Default True.

    Every damping ratio is that of the sampled, delayed loop (plant held over ``Ts``,
    the controller's Tustin realisation, ``Td`` of delay:
    :mod:`owpp_model.controllers.sampled_loop`).

    Returns
    -------
    LeadLagController
        ``design`` holds ``method="optimised"``, ``zeta_min`` (worst over the
        points, equal to the closed-loop eigenvalues' at those points),
        ``zeta_min_per_point``, ``target_zeta``, ``reached`` (``zeta_min >=
        zeta``), ``peak_gain``, ``gain_max``, ``stages``, ``evaluations``,
        ``seconds``, ``at_bounds`` (a sentence per parameter that ends on a bound of the
        optimiser: a stage ratio at :data:`ALPHA_MAX`, a time constant at :data:`T_MIN` or
        :data:`T_MAX`, the peak gain within 2 % of ``gain_max``) and, for the first point,
        :func:`describe_loop`'s record.

    Raises
    ------
    TuningError
        No operating points or a target outside (0, 1).
    ValueError
        A pair whose residue at the EM mode is zero (it cannot act).
    """
    lins = [lins] if isinstance(lins, LinearModel) else list(lins)
    if not lins:
        raise TuningError("tune_lead_lag needs at least one linear model (operating point)")
    if not 0 < zeta < 1:
        raise TuningError(f"target damping ratio must lie in (0, 1), got {zeta}")
    t0 = time.perf_counter()
    u_min = -u_max if u_min is None else u_min
    lam, R = em_residue(lins[0], input, output)
    Td = default_delay(input, output) if Td is None else float(Td)
    gmax = default_gain_max(output, u_min, u_max) if gain_max is None else float(gain_max)
    cap = math.inf if zeta_cap is None else float(zeta_cap) + CAP_MARGIN
    prob = _Problem(lins, input, output, Tw, gmax, cap, Ts=Ts, Td=Td, robust=False)
    best = None
    for sg, n, p0 in _starts(prob, lam, R * loop_lag(lam, Ts, Td), start):
        r = minimize(prob.cost, p0, args=(sg, n), method="Nelder-Mead",
                     options={"maxfev": max_evals, "xatol": 1e-3, "fatol": 1e-5})
        if best is None or r.fun < best[0] - 1e-3:
            best = (float(r.fun), sg, n, r.x)
    _, sg, n, x = best
    robust_run = None
    if robust:   # second stage: from the nominal optimum, with the margin penalties
        rob = _Problem(lins, input, output, Tw, gmax, cap, Ts=Ts, Td=Td, robust=True)
        r = minimize(rob.cost, x, args=(sg, n), method="Nelder-Mead",
                     options={"maxfev": max_evals, "xatol": 1e-3, "fatol": 1e-5})
        prob.n_eval += rob.n_eval
        Kr, str_ = _unpack(r.x, sg, n)
        kept = rob.cost(r.x, sg, n) < rob.cost(x, sg, n) and rob.zeta_min(Kr, str_) > 0
        robust_run = bool(kept)
        x = r.x if kept else x
    K, st = _unpack(x, sg, n)
    ctrl = LeadLagController(input, output, K, Tw, st[0][0], st[0][1], u_max, Ts, u_min=u_min,
                             stages=st, Td=Td)
    per_point = [_Problem([lin], input, output, Tw, gmax, Ts=Ts, Td=Td, robust=False).zeta_min(K, st)
                 for lin in lins]
    ctrl.design = {"method": "optimised", "mode": lam, "residue": R, "target_zeta": zeta,
                   "zeta_min": min(per_point), "zeta_min_per_point": per_point,
                   "reached": min(per_point) >= zeta, "peak_gain": peak_gain(K, st, Tw),
                   "gain_max": gmax, "stages": st, "evaluations": prob.n_eval,
                   "at_bounds": at_bounds(K, st, Tw, gmax), "robust_stage": robust_run,
                   "robust_variants_stable": bool(np.all(
                       _Problem(lins, input, output, Tw, gmax, Ts=Ts, Td=Td, robust=True)
                       .zetas(st, np.array([K]))[1:] > 0)),
                   "seconds": time.perf_counter() - t0}
    loop = describe_loop(lins[0], ctrl)
    loop.pop("zeta_min")      # the worst over all points is the design's figure
    ctrl.design.update(loop)
    return ctrl


__all__ = ["ROBUST_DELAY_S", "ROBUST_GAINS", "ROBUST_WEIGHT", "at_bounds",
           "ALPHA_MAX", "T_MAX", "T_MIN", "TuningError", "Y_REF", "default_gain_max", "peak_gain",
           "screen_lead_lag", "tune_lead_lag", "CAP_MARGIN", "EFFORT_WEIGHT"]
