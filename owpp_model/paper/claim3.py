"""Claim 3 redone: none / PSS / lead-lag (residue, optimised) / neural (online, frozen) compared.

Two tests, as the paper has them: the paper's linear test (``scenarios.paper_linear``:
ΔM2 = 0.01 at 0 s, ΔPw = 0.1 pu at 5 s, 10 s, on the linear model, table (f)) and the
paper's heavy nonlinear scenario (``scenarios.paper_nonlinear_heavy``:
ΔPm = 0.05 pu at 0 s, a 7-cycle fault at the infinite bus at 10 s, 20 s) on
the nonlinear model, at both Table 1 points and at points between them
(P, Pw and Qw interpolated linearly from LIGHT to HEAVY). Pure computation:
:func:`run_study` returns plain dataclasses, :func:`tables` turns them into
tables of strings (columns, rows), :func:`to_markdown` into markdown.

Controllers (:data:`KINDS`), each designed or pre-trained at one point:

* ``none``;
* ``PSS`` -- :func:`~owpp_model.controllers.pss.design_pss` on Δω, ζ target 0.15;
* ``lead-lag residue`` -- :func:`~owpp_model.controllers.lead_lag.design.design_lead_lag`
  at the ζ target, what it gives (the residue design, or the optimiser at
  the target when the residue design misses: ``method`` says which);
* ``lead-lag optimised`` -- :func:`~owpp_model.controllers.lead_lag.tuning.tune_lead_lag`
  (maximises the smallest closed-loop damping within its gain bound);
* ``lead-lag robust`` -- one fixed controller for the whole range: ``tune_lead_lag``
  over the study's five points from LIGHT to HEAVY and the neighbours of the two
  Table 1 points (P ± 0.05, Pw ± 0.1, :func:`owpp_model.controllers.best_pair.neighbours`),
  the worst point counting (:func:`robust_design`); the benchmark an adaptive
  controller must beat, since adapting is worth something only where one fixed
  design cannot cover the range;
* ``neural online`` -- ``pretrained_controller`` (shipped weights, never
  written), learning online;
* ``neural frozen`` -- the same weights with learning switched off
  (``adapt_identifier = adapt_controller = False`` on the object).

Lead-lag and neural act on M2 from δ or Vt (:data:`OUTPUTS`); none and the
PSS do not depend on the pair. Nothing here is tuned to any result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..model.actuators import headroom
from ..model.equilibrium import OperatingPoint, solve_operating_point
from ..model.linear import LinearModel, linearize
from ..model.params import HEAVY, LIGHT, OperatingConditions, SystemParams
from ..simulation.linear import simulate_linear
from ..simulation.nonlinear import simulate
from ..simulation.result import eigen_damping
from ..simulation.scenarios import Scenario, paper_linear, paper_nonlinear_heavy

__all__ = ["BETWEEN", "KINDS", "OUTPUTS", "RANGE", "ZETA_TARGETS", "Claim3Study", "Point", "Run",
           "StudyInputError", "conditions_at", "design", "robust_design", "run_one", "run_study",
           "tables", "to_markdown"]

KINDS = ("none", "PSS", "lead-lag residue", "lead-lag optimised", "lead-lag robust", "neural online",
         "neural frozen")
"""Controllers compared, in table order."""
PAIR_FREE = ("none", "PSS")
"""Controllers that do not depend on the M2 pair (one row each)."""
OUTPUTS = ("delta", "Vt")
"""Measured signals of the M2 pairs compared (the paper's δ → M2 and Vt → M2)."""
ZETA_TARGETS = (0.15, 0.2, 0.3)
"""ζ targets of the sensitivity table (b)."""
BETWEEN = (0.25, 0.5, 0.75)
"""Fractions from LIGHT to HEAVY of the off-design points between them."""
ZETA = 0.15
"""The design target of tables (a), (c), (d), (e)."""
_PAIR_NAME = {"delta": "δ→M2", "Vt": "Vt→M2"}
RANGE = "light–heavy"
"""The "designed at" of the robust fixed design: the whole range of the study."""


class StudyInputError(ValueError):
    """A study argument outside what the study knows (kind, output, fraction)."""


def conditions_at(frac: float) -> OperatingConditions:
    """Conditions ``frac`` of the way from LIGHT (0) to HEAVY (1): P, Pw, Qw linear, Vt = 1.

    Raises StudyInputError outside [0, 1].
    """
    if not 0.0 <= frac <= 1.0:
        raise StudyInputError(f"the fraction between LIGHT and HEAVY must lie in [0, 1], got {frac}")
    f = float(frac)
    if f in (0.0, 1.0):   # exactly the Table 1 points (the neural weights' cache key depends on them)
        return LIGHT if f == 0.0 else HEAVY

    def mix(a: float, b: float) -> float:
        return (1.0 - f) * a + f * b

    return OperatingConditions(P=mix(LIGHT.P, HEAVY.P), Vt=mix(LIGHT.Vt, HEAVY.Vt),
                               Pw=mix(LIGHT.Pw, HEAVY.Pw), Qw=mix(LIGHT.Qw, HEAVY.Qw))


def point_name(frac: float) -> str:
    """``"light"``, ``"heavy"`` or the fraction (``"0.25"``)."""
    return {0.0: "light", 1.0: "heavy"}.get(float(frac), f"{frac:g}")


@dataclass(frozen=True)
class Point:
    """One operating point of the study: its fraction from LIGHT to HEAVY, op and linear model."""

    frac: float
    op: OperatingPoint
    lin: LinearModel

    @property
    def name(self) -> str:
        return point_name(self.frac)

    @classmethod
    def at(cls, frac: float, params: SystemParams | None = None) -> Point:
        p = params or SystemParams()
        op = solve_operating_point(p, conditions_at(frac))
        return cls(float(frac), op, linearize(op))


def design(kind: str, output: str, point: Point, zeta: float = ZETA) -> Any:
    """The controller ``kind`` for ``output -> M2`` (or the PSS) designed at ``point``.

    Returns None for ``"none"``. Neural weights come from the shipped cache
    (``pretrained_controller(..., save=False)``: a miss is pre-trained in
    memory, nothing is written); ``"neural frozen"`` switches off both
    networks' learning on the returned object.
    """
    if kind not in KINDS:
        raise StudyInputError(f"unknown controller kind {kind!r}; the study knows {KINDS}")
    if output not in OUTPUTS:
        raise StudyInputError(f"unknown output {output!r}; the study compares {OUTPUTS} -> M2")
    if kind == "none":
        return None
    if kind == "PSS":
        from ..controllers.pss import design_pss

        return design_pss(point.lin, "omega", zeta)
    if kind == "lead-lag residue":
        from ..controllers.lead_lag.design import design_lead_lag

        return design_lead_lag(point.lin, "M2", output, zeta)
    if kind == "lead-lag optimised":
        from ..controllers.lead_lag.tuning import tune_lead_lag

        return tune_lead_lag([point.lin], "M2", output, zeta=zeta)
    if kind == "lead-lag robust":
        return robust_design(output, point.op.params, zeta)
    from ..controllers.pretrain import pretrained_controller

    nn = pretrained_controller(point.op.params, point.op, output=output, input="M2", save=False)
    if kind == "neural frozen":   # the public learning switches (constructor options) on the object
        nn.adapt_identifier = False
        nn.adapt_controller = False
    return nn


_ROBUST: dict[tuple[str, SystemParams, float], Any] = {}


def robust_design(output: str, params: SystemParams | None = None, zeta: float = ZETA) -> Any:
    """One lead-lag ``output -> M2`` for the whole range: :func:`tune_lead_lag` on the linear
    models of the five study points (LIGHT, :data:`BETWEEN`, HEAVY) and of the feasible
    neighbours of LIGHT and HEAVY (P ± 0.05, Pw ± 0.1), the worst point counting.
    Computed once per (output, params, zeta) in a process (it is a pure function)."""
    from ..controllers.best_pair import neighbours
    from ..controllers.lead_lag.tuning import tune_lead_lag

    p = params or SystemParams()
    key = (output, p, float(zeta))
    if key not in _ROBUST:
        pts = [Point.at(f, p) for f in (0.0, *BETWEEN, 1.0)]
        lins = [pt.lin for pt in pts] + neighbours(pts[0].op) + neighbours(pts[-1].op)
        _ROBUST[key] = tune_lead_lag(lins, "M2", output, zeta=zeta)
    c = _ROBUST[key]
    c.reset()
    return c


@dataclass(frozen=True)
class Run:
    """One simulated run and its metrics (NaN where undefined).

    Attributes
    ----------
    point, designed_at : str
        Where it ran and where its controller was designed (point names).
    kind, output : str
        Controller kind and measured signal (``"–"`` for none / PSS).
    zeta_target : float
    limits : bool
        Actuator headroom clip on (the real limits) or off.
    status : str
        ``"ok"``, ``"pole_slip"``, ...
    t_end : float
        Last simulated time, s (the pole slip's time when it slipped).
    itae, settling, peak_domega, limit_pct : float
        ITAE of Δω (pu·s²), 2 % settling time (s), peak |Δω| (pu), time at
        limit (% of run); NaN unless ``status == "ok"``.
    zeta_cl : float
        Smallest damping ratio of all closed-loop modes of the linear model at
        the run's point with the controller (NaN for the neural one).
    method : str
        The lead-lag's design method (``"residue"`` / ``"optimised"``) or "".
    """

    point: str
    designed_at: str
    kind: str
    output: str
    zeta_target: float
    limits: bool
    status: str
    t_end: float
    itae: float
    settling: float
    peak_domega: float
    limit_pct: float
    zeta_cl: float
    method: str = ""


def run_one(ctrl: Any, kind: str, output: str, point: Point, designed_at: str, *,
            zeta_target: float = ZETA, limits: bool = True,
            scenario: Callable[[], Scenario] = paper_nonlinear_heavy, linear: bool = False) -> Run:
    """Simulate one controller at one point and collect its :class:`Run` (``linear``: on the
    point's linear model with :func:`owpp_model.simulate_linear`)."""
    if ctrl is not None:
        ctrl.reset()
    res = (simulate_linear(point.lin, scenario(), ctrl, actuator_limits=limits) if linear
           else simulate(point.op, scenario(), ctrl, actuator_limits=limits))
    m = res.metrics if res.status == "ok" else {}

    def g(k: str) -> float:
        return float(m.get(k, math.nan))

    zc = eigen_damping(point.lin, ctrl)["zeta_min_cl"]
    method = str(getattr(ctrl, "design", {}).get("method", "")) if ctrl is not None else ""
    return Run(point.name, designed_at, kind, "–" if kind in PAIR_FREE else output, zeta_target,
               limits, res.status, float(res.t[-1]) if res.t.size else 0.0, g("itae_omega"),
               g("settling_time_s"), g("peak_domega"), g("time_at_limit_pct"), float(zc), method)


@dataclass
class Claim3Study:
    """Every run of the study by table, the actuator's headroom and the time spent.

    ``main`` (a), ``zeta`` (b), ``off_design`` (d: designed at light or
    heavy, run at the others), ``no_limits`` (e: table (a)'s controllers
    without the headroom clip), ``linear`` (f: the paper's linear test, table (a)'s
    controllers on the linear model); (c) is drawn from ``main``. ``headroom`` maps
    a point name to M2's (value, down, up); ``seconds`` the wall time per part.
    """

    main: list[Run] = field(default_factory=list)
    zeta: list[Run] = field(default_factory=list)
    off_design: list[Run] = field(default_factory=list)
    no_limits: list[Run] = field(default_factory=list)
    linear: list[Run] = field(default_factory=list)
    headroom: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)


def _controllers(kinds: Sequence[str], outputs: Sequence[str]) -> list[tuple[str, str]]:
    """(kind, output) of the rows: pair-free kinds once, the others per output."""
    rows = [(k, "delta") for k in kinds if k in PAIR_FREE]
    rows += [(k, y) for y in outputs for k in kinds if k not in PAIR_FREE]
    return rows


def run_study(params: SystemParams | None = None, *, parts: str = "abdef",
              kinds: Sequence[str] = KINDS, outputs: Sequence[str] = OUTPUTS,
              between: Sequence[float] = BETWEEN, zetas: Sequence[float] = ZETA_TARGETS,
              log: Callable[[str], Any] | None = None) -> Claim3Study:
    """Run the claim-3 study (module docstring); a subset with ``parts``/``kinds``/``outputs``.

    Parameters
    ----------
    params : SystemParams, optional
    parts : str
        Letters of the tables to compute: ``a`` main, ``b`` ζ targets, ``d``
        off-design, ``e`` without the headroom clip, ``f`` the paper's linear test
        ((c) comes from ``a``).
    kinds, outputs : sequence of str
        Controllers and M2 pairs (subsets of :data:`KINDS`, :data:`OUTPUTS`).
    between : sequence of float
        Off-design fractions between LIGHT and HEAVY.
    zetas : sequence of float
        Targets of table (b).
    log : callable, optional
        Called with a line per part.
    """
    study = Claim3Study()
    pts = {f: Point.at(f, params) for f in (0.0, 1.0, *between)}
    ends = (pts[0.0], pts[1.0])
    for pt in pts.values():
        study.headroom[pt.name] = (pt.op.u["M2"], *headroom(pt.op, "M2"))
    rows = _controllers(kinds, outputs)
    designs = {(k, y, e.name): design(k, y, e) for k, y in rows for e in ends}
    t0 = time.perf_counter()
    if "a" in parts or "d" in parts:
        study.main = [run_one(designs[k, y, e.name], k, y, e, _designed_at(k, e))
                      for e in ends for k, y in rows]
    study.seconds["a"] = time.perf_counter() - t0
    for part, fn in (("b", _zeta_part), ("d", _off_design_part), ("e", _no_limits_part),
                     ("f", _linear_part)):
        if part in parts:
            t0 = time.perf_counter()
            fn(study, pts, designs, rows, zetas=zetas, outputs=outputs)
            study.seconds[part] = time.perf_counter() - t0
        if log is not None and part in study.seconds:
            log(f"claim3 ({part}): {study.seconds[part]:.1f} s")
    return study


def _designed_at(kind: str, point: Point) -> str:
    return RANGE if kind == "lead-lag robust" else point.name


def _linear_part(study: Claim3Study, pts, designs, rows, **_: Any) -> None:
    for e in (pts[0.0], pts[1.0]):
        for k, y in rows:
            study.linear.append(run_one(designs[k, y, e.name], k, y, e, _designed_at(k, e),
                                        scenario=paper_linear, linear=True))


def _zeta_part(study: Claim3Study, pts, designs, rows, *, zetas, outputs) -> None:
    for e in (pts[0.0], pts[1.0]):
        for y in outputs:
            for z in zetas:
                c = design("lead-lag residue", y, e, z)
                study.zeta.append(run_one(c, "lead-lag residue", y, e, e.name, zeta_target=z))


def _off_design_part(study: Claim3Study, pts, designs, rows, **_: Any) -> None:
    for e in (pts[0.0], pts[1.0]):
        for pt in pts.values():
            if pt is e:
                continue
            for k, y in rows:
                if k in ("none", "lead-lag robust") and e.frac == 1.0:
                    continue    # nothing designed, or one design for the range: one row
                c = designs[k, y, e.name]   # run_one resets it (the neural one to its weights)
                at = "–" if k == "none" else _designed_at(k, e)
                study.off_design.append(run_one(c, k, y, pt, at))


def _no_limits_part(study: Claim3Study, pts, designs, rows, **_: Any) -> None:
    for e in (pts[0.0], pts[1.0]):
        for k, y in rows:
            study.no_limits.append(run_one(designs[k, y, e.name], k, y, e, _designed_at(k, e),
                                           limits=False))


# ---------------------------------------------------------------------- tables
Table = tuple[tuple[str, ...], list[tuple[str, ...]]]
"""(column names, rows of formatted cells)."""


def _num(v: float, digits: int = 3) -> str:
    if math.isnan(v):
        return "–"
    if math.isinf(v):
        return "not settled"
    return f"{v:.{digits}g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"


def _status(r: Run) -> str:
    return "ok" if r.status == "ok" else f"{r.status.replace('_', ' ')} at {r.t_end:.2f} s"


def _name(r: Run) -> str:
    if r.kind == "PSS":
        return "PSS Δω→Upss"
    return r.kind if r.kind in PAIR_FREE else f"{r.kind} {_PAIR_NAME[r.output]}"


def _main_table(runs: list[Run]) -> Table:
    cols = ("point", "controller", "status", "ITAE Δω", "settling s", "peak |Δω| pu",
            "time at limit %", "ζ_min linear")
    return cols, [(r.point, _name(r), _status(r), _num(r.itae), _num(r.settling, 3),
                   _num(r.peak_domega), _num(r.limit_pct), _num(r.zeta_cl)) for r in runs]


def _zeta_table(runs: list[Run]) -> Table:
    cols = ("point", "pair", "ζ target", "method", "status", "ITAE Δω", "time at limit %",
            "ζ_min linear")
    return cols, [(r.point, _PAIR_NAME[r.output], f"{r.zeta_target:g}", r.method, _status(r),
                   _num(r.itae), _num(r.limit_pct), _num(r.zeta_cl)) for r in runs]


def _ratio(a: float, b: float) -> str:
    return _num(a / b) if math.isfinite(a) and math.isfinite(b) and b > 0 else "–"


def _neural_table(runs: list[Run]) -> Table:
    by = {(r.point, r.kind, r.output): r for r in runs}
    cols = ("point", "pair", "online: status", "online: ITAE", "frozen: status", "frozen: ITAE",
            "ITAE online / frozen")
    rows = []
    for (pt, k, y), on in by.items():
        fr = by.get((pt, "neural frozen", y))
        if k != "neural online" or fr is None:
            continue
        rows.append((pt, _PAIR_NAME[y], _status(on), _num(on.itae), _status(fr), _num(fr.itae),
                     _ratio(on.itae, fr.itae)))
    return cols, rows


def _cell(r: Run) -> str:
    """ITAE or the pole slip's time, then the linear ζ_min at the run point where defined."""
    v = _num(r.itae) if r.status == "ok" else f"slip {r.t_end:.1f} s"
    return v if math.isnan(r.zeta_cl) else f"{v} (ζ {_num(r.zeta_cl, 2)})"


def _off_table(main: list[Run], off: list[Run], points: Sequence[str]) -> Table:
    cells: dict[tuple[str, str, str], dict[str, str]] = {}
    for r in [*main, *off]:
        d = "–" if r.kind == "none" else r.designed_at
        cells.setdefault((_name(r), d, r.kind), {})[r.point] = _cell(r)
    cols = ("controller", "designed at", *(f"run at {p}" for p in points))
    rows = [(n, d, *(c.get(p, "") for p in points)) for (n, d, _), c in cells.items()]
    rows.sort(key=lambda row: (row[1] != "–", row[1] != "light"))
    return cols, rows


def _limits_table(main: list[Run], free: list[Run]) -> Table:
    by = {(r.point, r.kind, r.output): r for r in main}
    cols = ("point", "controller", "with limit: status", "with limit: ITAE", "time at limit %",
            "no limit: status", "no limit: ITAE", "ITAE no limit / with limit")
    rows = []
    for f in free:
        w = by.get((f.point, f.kind, f.output))
        if w is None:
            continue
        rows.append((f.point, _name(f), _status(w), _num(w.itae), _num(w.limit_pct), _status(f),
                     _num(f.itae), _ratio(f.itae, w.itae)))
    return cols, rows


def _linear_table(runs: list[Run]) -> Table:
    cols = ("point", "controller", "status", "ITAE Δω", "peak |Δω| pu", "time at limit %",
            "ζ_min linear")
    return cols, [(r.point, _name(r), _status(r), _num(r.itae), _num(r.peak_domega),
                   _num(r.limit_pct), _num(r.zeta_cl)) for r in runs]


def tables(study: Claim3Study) -> dict[str, Table]:
    """The study's tables: ``headroom``, ``a`` … ``f`` (those computed), cells as strings."""
    out: dict[str, Table] = {"headroom": (
        ("point", "M2", "down-headroom", "up-headroom"),
        [(n, f"{v:.4g}", f"{d:.3g}", f"{u:.3g}") for n, (v, d, u) in study.headroom.items()])}
    if study.main:
        out["a"] = _main_table(study.main)
        out["c"] = _neural_table(study.main)
    if study.zeta:
        out["b"] = _zeta_table(study.zeta)
    if study.off_design:
        names = sorted({r.point for r in study.off_design} | {"light", "heavy"},
                       key=lambda n: {"light": 0.0, "heavy": 1.0}.get(n, float(n) if n[0].isdigit()
                                                                      else 2.0))
        out["d"] = _off_table(study.main, study.off_design, names)
    if study.no_limits:
        out["e"] = _limits_table(study.main, study.no_limits)
    if study.linear:
        out["f"] = _linear_table(study.linear)
    return out


def to_markdown(table: Table) -> str:
    """A table as GitHub markdown (``|`` in a cell escaped)."""
    cols, rows = table

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(cols), line(["---"] * len(cols)), *(line(r) for r in rows)])
