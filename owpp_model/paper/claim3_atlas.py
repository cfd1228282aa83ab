"""Claim 3 over the operating range: the atlas at both Table 1 points, summed up in tables.

:func:`atlas_verdict` computes, around each Table 1 point (axes Pw × P, the
controllers designed at that point), the small-signal map (:func:`small_signal_atlas`)
and, optionally, the CCT map (:func:`transient_atlas`: the transient CCT, first swing and
back swing, and the post-fault equilibrium's ζ_min) and the CCT against the simulation
window at a few points (:func:`owpp_model.atlas.window.window_ccts`);
:func:`verdict_tables` turns them into the tables of ``docs/reproduction.md`` (claim 3,
"over the operating range") and of the report's ``atlas`` section. Shares are of the
feasible cells.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..atlas.atlas_map import AtlasMap, small_signal_atlas
from ..atlas.grid import solve_cells
from ..atlas.post_fault import post_fault_zeta_min
from ..atlas.small_signal import AtlasDesign, small_signal_map, with_neural
from ..atlas.transient import FaultSpec
from ..atlas.transient_map import TransientMap, transient_atlas
from ..atlas.window import WINDOWS_S, window_ccts
from ..model.equilibrium import solve_operating_point
from ..model.options import ModelOptions
from ..model.params import HEAVY, LIGHT, OperatingConditions, SystemParams

__all__ = ["CCT_UPPER", "GAIN", "POINTS", "REVIEWED_CELL", "WINDOW_CONTROLLERS", "AtlasVerdict",
           "Table", "WindowRow", "atlas_verdict", "verdict_tables", "window_rows"]

POINTS: dict[str, OperatingConditions] = {"light": LIGHT, "heavy": HEAVY}
"""The design points: the paper's Table 1."""
GAIN = 0.05
"""A change of ζ_min counted as a gain or a loss (absolute, dimensionless)."""
CONTROLLER_NAMES = {"none": "none", "pss": "PSS Δω→Upss (fixed)",
                    "lead_lag_fixed": "lead-lag δ→M2 (fixed)",
                    "lead_lag_redesigned": "lead-lag δ→M2 (re-designed per cell)",
                    "neural": "neural δ→M2 (pre-trained at the point, learning online)"}
"""Names of the controllers in the tables."""
CCT_CONTROLLERS = ("none", "pss", "lead_lag_fixed", "lead_lag_redesigned", "neural")
"""The controllers of the CCT maps: the small-signal ones and the paper's adaptive one."""
CCT_UPPER = 2.0
"""Upper bound of the CCT search, s (the study's largest: the transient CCT of a lightly
loaded generator exceeds 1 s)."""
REVIEWED_CELL = ("light", 5, 2)
"""The light map's cell (point, ix, iy of the 12 × 12 CCT grid: Pw 0.456, P 0.092) where the
issue-21 review measured the CCT's dependence on the window."""
WINDOW_CONTROLLERS = ("none", "pss", "lead_lag_fixed", "neural")
"""The controllers of the window table."""

Table = tuple[tuple[str, ...], list[tuple[str, ...]]]
"""(columns, rows) of strings."""


@dataclass(frozen=True)
class AtlasVerdict:
    """The maps at each point of :data:`POINTS`.

    Attributes
    ----------
    small_signal : dict of str to AtlasMap
    cct : dict of str to TransientMap
        Empty when not computed.
    seconds : dict of str to float
        Wall time of each part, s.
    """

    small_signal: dict[str, AtlasMap]
    cct: dict[str, TransientMap] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    window: list[WindowRow] = field(default_factory=list)


@dataclass(frozen=True)
class WindowRow:
    """One point and controller of the window table.

    Attributes
    ----------
    where : str
        The point's name (``"light"``, ``"heavy"``: the Table 1 points; ``"reviewed cell"``).
    conditions : OperatingConditions
    controller : str
    post_fault_zeta_min : float
        ζ_min of the post-fault equilibrium's closed loop (:mod:`owpp_model.atlas.post_fault`).
    cct : dict of (str, float) to float
        ``(criterion, window) ->`` CCT, s (:func:`owpp_model.atlas.window.window_ccts`).
    bound : dict of (str, float) to str
        The same keys -> ``cct_bound``.
    """

    where: str
    conditions: OperatingConditions
    controller: str
    post_fault_zeta_min: float
    cct: dict
    bound: dict


def window_rows(params: SystemParams, points: dict[str, tuple[OperatingConditions, AtlasDesign]],
                controllers: tuple[str, ...] = WINDOW_CONTROLLERS, *,
                windows: tuple[float, ...] = WINDOWS_S, upper: float = CCT_UPPER,
                fault: FaultSpec | None = None) -> list[WindowRow]:
    """The CCT of each point and controller with both criteria at each window.

    Parameters
    ----------
    params : SystemParams
    points : dict of str to (OperatingConditions, AtlasDesign)
        Name -> the point and the controllers' design (with the neural controller when
        ``neural`` is asked for).
    controllers : tuple of str
        Of ``none``, ``pss``, ``lead_lag_fixed``, ``neural``.
    windows, upper, fault
        As :func:`owpp_model.atlas.window.window_ccts` (default fault: :class:`FaultSpec()`).
    """
    from ..study.chunk import _controller  # the study's mapping of names to objects

    fault = fault or FaultSpec()
    o = ModelOptions()
    rows, pairs = [], []
    for where, (cond, design) in points.items():
        op = solve_operating_point(params, cond, o)
        states = solve_cells(params, o, [cond])
        ss = small_signal_map(params, o, states, design, controllers)
        zeta = post_fault_zeta_min(params, o, states, design, ss)[:, 0]
        for i, name in enumerate(controllers):
            rows.append((where, cond, name, float(zeta[i])))
            pairs.append((op, _controller(name, design, ss, 0)))
    got = window_ccts(pairs, fault, windows=windows, upper=upper)
    return [WindowRow(where, cond, name, z, {key: r[k]["cct_s"] for key, r in got.items()},
                      {key: r[k]["cct_bound"] for key, r in got.items()})
            for k, (where, cond, name, z) in enumerate(rows)]

def atlas_verdict(params: SystemParams | None = None, *, n_ss: int = 40, n_cct: int = 12,
                  cct: bool = True, upper: float = CCT_UPPER, window: bool = True) -> AtlasVerdict:
    """The small-signal (``n_ss`` × ``n_ss``) and CCT (``n_cct`` × ``n_cct``) maps at both points.

    Parameters
    ----------
    params : SystemParams, optional
        Default: the paper's.
    n_ss, n_cct : int
        Cells per axis of the two maps.
    cct : bool
        Also compute the CCT maps of :data:`CCT_CONTROLLERS` (the neural controller
        pre-trained at each point: shipped weights; 1-2 min each on one core, against 0.5 s
        for the small-signal maps).
    upper : float
        Upper bound of the CCT search, s.
    window : bool
        With ``cct``: also the window table (:func:`window_rows`) at both points and, when
        ``n_cct`` is 12, the :data:`REVIEWED_CELL` (about 40 s).
    """
    p = params or SystemParams()
    ss, tr, secs = {}, {}, {}
    rows: list[WindowRow] = []
    for name, base in POINTS.items():
        t0 = time.perf_counter()
        ss[name] = small_signal_atlas(p, base, x="Pw", y="P", n_x=n_ss, n_y=n_ss)
        secs[f"small-signal {name}"] = time.perf_counter() - t0
        if cct:
            t0 = time.perf_counter()
            tr[name] = transient_atlas(p, base, x="Pw", y="P", n_x=n_cct, n_y=n_cct,
                                       design=ss[name].design, upper=upper,
                                       controllers=CCT_CONTROLLERS)
            secs[f"CCT {name}"] = time.perf_counter() - t0
    if cct and window:
        t0 = time.perf_counter()
        name, ix, iy = REVIEWED_CELL
        g = tr[name].grid
        designs = {n: tr[n].design for n in POINTS}
        pts = {n: (POINTS[n], designs[n]) for n in POINTS}
        if g.shape == (12, 12):             # the reviewed cell is one of the 12 x 12 grid's
            pts["reviewed cell"] = (g.conditions([ix * g.y.size + iy])[0], designs[name])
        rows = window_rows(p, {k: (c, with_neural(d, p)) for k, (c, d) in pts.items()},
                           upper=upper)
        secs["window table"] = time.perf_counter() - t0
    return AtlasVerdict(ss, tr, secs, rows)


ZETA_TOL = 1e-9
"""Rounding allowance of the ζ_min thresholds: an undamped mode computed as ζ = -1e-12 under
one CPU's BLAS kernels and +1e-12 under another's counts as ζ ≥ 0 on both."""


def _zeta(v: float) -> str:
    """ζ to three decimals, without the sign of a value that rounds to zero."""
    return "0.000" if abs(v) < 5e-4 else f"{v:.3f}"


def _pct(share: float) -> str:
    """A share as a percentage to 0.1 % (so that 1,566 of 1,567 is not "100 %")."""
    return f"{100 * share:.1f} %"


def _small_signal_rows(name: str, m: AtlasMap) -> list[tuple[str, ...]]:
    f = m.feasible
    rows = []
    for k, c in enumerate(m.controllers):
        v = m.zeta_min[k][f]
        ok = v[np.isfinite(v)]
        rows.append((name, CONTROLLER_NAMES[c], _pct(np.mean(ok >= -ZETA_TOL)),
                     _pct(np.mean(ok >= 0.1)), _zeta(np.median(ok)), _zeta(np.min(ok))))
    return rows


def _gain_row(name: str, m: AtlasMap) -> tuple[str, ...]:
    f = m.feasible
    c = list(m.controllers)
    z = {n: m.zeta_min[c.index(n)] for n in c}
    d = (z["lead_lag_redesigned"] - z["lead_lag_fixed"])[f]
    X, Y = np.meshgrid(m.grid.x, m.grid.y, indexing="ij")
    weak = f & (z["lead_lag_fixed"] < 0.1)
    near = (z["pss"] >= z["lead_lag_redesigned"] - 0.01)[f]
    pss_bad = f & (z["pss"] < -ZETA_TOL)
    at = POINTS[name]
    return (name, f"Pw {at.Pw:g}, P {at.P:g}", f"{int(f.sum())}", _pct(np.nanmean(d >= GAIN)),
            _pct(np.nanmean(d <= -GAIN)), f"{np.nanmedian(d):+.3f}",
            f"Pw {np.median(X[weak]):.2f}, P {np.median(Y[weak]):.2f}" if weak.any() else "–",
            _pct(np.mean(z["pss"][f] >= z["lead_lag_fixed"][f])), _pct(np.mean(near)),
            f"P ≤ {np.max(Y[pss_bad]):.2f}" if pss_bad.any() else "nowhere")


def _cct_rows(name: str, tm: TransientMap) -> list[tuple[str, ...]]:
    f = tm.feasible
    fixed = tm.cct_s[tm.controllers.index("lead_lag_fixed")][f]
    rows = []
    for k, c in enumerate(tm.controllers):
        v = tm.cct_s[k][f]
        ok = np.isfinite(v)
        vs = ("–", "–") if c == "lead_lag_fixed" else (_pct(np.mean(v[ok] > fixed[ok])),
                                                       _pct(np.mean(v[ok] < fixed[ok])))
        z = tm.post_fault_zeta_min[k][f][ok]
        rows.append((name, CONTROLLER_NAMES[c], f"{np.median(v[ok]):.3f}", f"{np.min(v[ok]):.3f}",
                     _pct(np.mean(tm.cct_bound[k][f] == "upper")), *vs,
                     _pct(np.mean(z < -ZETA_TOL))))
    return rows


def _ccts(r: WindowRow, crit: str) -> str:
    """The CCTs of one criterion at every window, "a / b / c" s (≥ where at the bound)."""
    keys = sorted(k for k in r.cct if k[0] == crit)
    return " / ".join(("≥ " if r.bound[k] == "upper" else "") + f"{r.cct[k]:.3f}" for k in keys)


def _window_row(r: WindowRow) -> tuple[str, ...]:
    where = (r.where if r.where != "reviewed cell"
             else f"light map, Pw {r.conditions.Pw:.3f}, P {r.conditions.P:.3f}")
    return (where, CONTROLLER_NAMES[r.controller], _zeta(r.post_fault_zeta_min),
            _ccts(r, "window"), _ccts(r, "transient"))


def verdict_tables(v: AtlasVerdict) -> dict[str, Table]:
    """The tables: ``"ss"`` (ζ_min per controller), ``"gain"`` (re-design against the fixed
    design, and the PSS), ``"cct"`` (transient critical clearing times and the share of cells
    whose post-fault equilibrium is small-signal unstable, when computed), ``"window"`` (the CCT
    against the window with both criteria, when computed)."""
    out: dict[str, Table] = {
        "ss": (("point", "controller", "ζ_min ≥ 0", "ζ_min ≥ 0.1", "median ζ_min", "smallest ζ_min"),
               [r for n, m in v.small_signal.items() for r in _small_signal_rows(n, m)]),
        "gain": (("point", "designed at", "feasible cells", f"re-design gains ≥ {GAIN:g}",
                  f"re-design loses ≥ {GAIN:g}", "median change", "where the fixed lead-lag "
                  "has ζ_min < 0.1 (median)", "PSS ≥ fixed lead-lag", "PSS ≥ re-designed "
                  "− 0.01", "PSS leaves ζ_min < 0 at"),
                 [_gain_row(n, m) for n, m in v.small_signal.items()]),
    }
    if v.cct:
        out["cct"] = (("point", "controller", "median CCT (s)", "smallest CCT (s)",
                       "stable at the bound", "longer than fixed lead-lag",
                       "shorter than fixed lead-lag", "post-fault ζ_min < 0"),
                      [r for n, tm in v.cct.items() for r in _cct_rows(n, tm)])
    if v.window:
        w = " / ".join(f"{T:g}" for T in sorted({k[1] for k in v.window[0].cct}))
        out["window"] = (("point", "controller", "post-fault ζ_min",
                          f"CCT, synchronism to t_end = {w} s (before)",
                          f"CCT, transient: first and back swing, t_end = {w} s"),
                         [_window_row(r) for r in v.window])
    return out
