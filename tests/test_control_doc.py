"""docs/control.md recomputed: every number it states about the model is checked here.

Each table of the doc (after a ``<!-- control:key -->`` marker) is rebuilt
from the model and compared cell by cell, to the doc's rounding; the numbers
of the prose are checked one by one. Run times are not model facts (the doc
points at ``benchmarks/bench_simulate.py``). Every design and run is computed
once per module (``Study``). ``python tests/test_control_doc.py`` prints the
tables as the doc shows them.
"""

from __future__ import annotations

import dataclasses
import math
import re
from functools import cached_property
from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model import actuators as act
from owpp_model import scenarios as S
from owpp_model.best_pair import best_pair
from owpp_model.controllers import design_pss
from owpp_model.controllers.lead_lag import closed_loop_A, em_residue
from owpp_model.controllers.tuning import ALPHA_MAX, default_gain_max, tune_lead_lag
from owpp_model.metrics import settling_time
from owpp_model.simulation.result import last_event_time

DOC = Path(__file__).resolve().parents[1] / "docs" / "control.md"
NUM = re.compile(r"(?<![\w.])[-−]?\d+(?:\.\d+)?(?:e-?\d+)?")
P0 = om.SystemParams()
SYM = {"delta": "δ", "omega": "Δω", "delta2": "δ2"}
PAIR_INPUTS = ("M2", "delta2", "Pw", "Upss")


# ---------------------------------------------------------------- doc parsing and comparison

def _text() -> str:
    return DOC.read_text()


def _doc_table(key: str) -> tuple[list[str], list[list[str]]]:
    """(columns, rows) of the markdown table after ``<!-- control:key -->``."""
    return marked_table(_text(), f"<!-- control:{key} -->")


def _decimals(tok: str) -> int:
    if "e" in tok:
        mant, ex = tok.split("e")
        return (len(mant.split(".")[1]) if "." in mant else 0) - int(ex)
    return len(tok.split(".")[1]) if "." in tok else 0


def _nums(s: str) -> list[float]:
    return [float(x.replace("−", "-")) for x in NUM.findall(s)]


def _close(doc_tok: str, value: float) -> bool:
    """The doc's printed number equals ``value`` to its rounding (0.6 of the last digit, 0.5 %)."""
    x = float(doc_tok.replace("−", "-"))
    return abs(x - value) <= max(0.005 * abs(value), 1e-12) + 0.6 * 10 ** -_decimals(doc_tok)


def _same_cell(doc: str, model: str) -> bool:
    if re.sub(NUM, "#", doc).replace("−", "-") != re.sub(NUM, "#", model).replace("−", "-"):
        return False
    toks, b = NUM.findall(doc), _nums(model)
    return len(toks) == len(b) and all(_close(t, y) for t, y in zip(toks, b, strict=True))


def _check_table(key: str, cols: list[str], rows: list[list[str]]) -> None:
    dcols, drows = _doc_table(key)
    assert dcols == cols, f"table {key}: columns {dcols} in the doc, {cols} computed"
    assert len(drows) == len(rows), f"table {key}: {len(drows)} rows in the doc, {len(rows)} computed"
    bad = [(d, m) for dr, mr in zip(drows, rows, strict=True)
           for d, m in zip(dr, mr, strict=True) if not _same_cell(d, m)]
    assert not bad, f"table {key}: doc cell vs model: {bad}"


def _prose(fragment: str) -> str:
    """The doc's sentence containing ``fragment`` (asserts it is there)."""
    text = " ".join(_text().split())
    assert fragment in text, f"docs/control.md no longer says {fragment!r}"
    return fragment


# ---------------------------------------------------------------- formatting

def _f(x: float, d: int, extra: int) -> str:
    """``x`` with ``d`` decimals (``d + extra`` when comparing), '–' for NaN."""
    return "–" if x is None or not math.isfinite(x) else f"{x:.{d + extra}f}"


def _g(x: float, extra: int) -> str:
    return f"{x:.{3 + extra}g}"


def _stage_word(c) -> str:
    st = c.stage_list
    kind = ("lag" if all(a < b for a, b in st) else "lead" if all(a > b for a, b in st) else "stage")
    return f"{len(st)} {kind}{'s' if len(st) > 1 else ''}"


def _zmin(lin, ctrl) -> tuple[float, np.ndarray]:
    ev = np.linalg.eigvals(closed_loop_A(lin, ctrl))
    return float(np.min(-ev.real / np.abs(ev))), ev


# ---------------------------------------------------------------- the computation, once

class Study:
    """Every design and run the doc quotes, each computed on first use."""

    def __init__(self) -> None:
        self.op = {p: om.solve_operating_point(P0, c) for p, c in (("light", om.LIGHT), ("heavy", om.HEAVY))}
        self.lin = {p: om.linearize(o) for p, o in self.op.items()}
        self._d: dict = {}
        self._r: dict = {}

    def design(self, point: str, kind: str, inp: str, out: str):
        """kind: 'residue' (design_lead_lag optimise=False), 'optimised' (tune_lead_lag), 'design'."""
        key = (point, kind, inp, out)
        if key not in self._d:
            lin = self.lin[point]
            lo, hi = (act.UPSS_MIN, act.UPSS_MAX) if inp == "Upss" else (-0.1, 0.1)
            if kind == "pss":
                self._d[key] = design_pss(lin, out)
            elif kind == "optimised":
                self._d[key] = tune_lead_lag(lin, inp, out, u_min=lo, u_max=hi)
            else:
                self._d[key] = om.design_lead_lag(lin, inp, out, 0.15, u_min=lo, u_max=hi,
                                                  optimise=kind == "design")
        return self._d[key]

    def run(self, point: str, ctrl_key: tuple | None, anti_windup: bool = True):
        key = (point, ctrl_key, anti_windup)
        if key not in self._r:
            c = None if ctrl_key is None else self.design(point, *ctrl_key)
            if c is not None and not anti_windup:
                c = dataclasses.replace(c, anti_windup=False)
            self._r[key] = om.simulate(self.op[point], S.paper_nonlinear_heavy(), c)
        return self._r[key]

    @cached_property
    def acting_pairs(self) -> list[tuple[str, str]]:
        lin = self.lin["light"]
        pairs = []
        for out in lin.outputs:
            for inp in om.CONTROL_INPUTS:
                try:
                    em_residue(lin, inp, out)
                except ValueError:
                    continue
                pairs.append((inp, out))
        return pairs

    @cached_property
    def best(self):
        return best_pair(self.op["heavy"], S.paper_nonlinear_heavy(), lin=self.lin["heavy"])

    @cached_property
    def best3(self):
        return best_pair(self.op["heavy"], S.paper_nonlinear_heavy(), lin=self.lin["heavy"], n_simulate=3)


@pytest.fixture(scope="module")
def st() -> Study:
    return Study()


# ---------------------------------------------------------------- the tables, as the doc shows them

def _last_at_limit(r) -> float:
    return float(r.t[np.abs(r.u_cmd - r.u) > 1e-9][-1])


def table_antiwindup(st: Study, extra: int = 0):
    cols = ["point", "anti-windup", "ITAE Δω", "time at limit", "last time at limit"]
    rows = []
    for point in ("heavy", "light"):
        for aw, name in ((False, "naive clip"), (True, "back-calculation")):
            r = st.run(point, ("residue", "M2", "delta"), aw)
            m = r.metrics
            rows.append([point, name, _f(m["itae_omega"], 3, extra),
                         f"{_f(m['time_at_limit_pct'], 1, extra)} %", f"{_f(_last_at_limit(r), 1, extra)} s"])
    return cols, rows


def table_pairs(st: Study, extra: int = 0):
    cols = ["output → input", "light: residue ζ_min", "light: optimised ζ_min (K, stages)",
            "heavy: residue ζ_min", "heavy: optimised ζ_min"]
    rows = []
    for inp, out in st.acting_pairs:
        if inp not in PAIR_INPUTS:
            continue
        row = [f"{out} → {inp}"]
        for point in ("light", "heavy"):
            res = st.design(point, "residue", inp, out).design["zeta_min"]
            opt = st.design(point, "optimised", inp, out)
            o = _f(opt.design["zeta_min"], 3, extra)
            if point == "light":
                o += f" ({_g(opt.K, extra)}, {len(opt.stage_list)})"
            row += [_f(res, 3, extra), o]
        rows.append(row)
    return cols, rows


RUNS = [("none", None), ("PSS Δω", ("pss", "Upss", "omega")), ("PSS Pe", ("pss", "Upss", "Pe")),
        ("lead-lag δ→M2 residue", ("residue", "M2", "delta")),
        ("lead-lag δ→M2 optimised", ("optimised", "M2", "delta")),
        ("lead-lag Vt→M2 residue", ("residue", "M2", "Vt")),
        ("lead-lag Vt→M2 optimised", ("optimised", "M2", "Vt")),
        ("lead-lag Vt→M2 `design_lead_lag`", ("design", "M2", "Vt"))]


def _label(st: Study, point: str, name: str, key) -> str:
    if key is None:
        return name
    c = st.design(point, *key)
    k = f"K = {c.K:.3g}" if abs(c.K) >= 1 else f"K = {c.K:.2g}"
    return f"{name} ({k})" if key[0] in ("pss", "residue") else f"{name} ({k}, {_stage_word(c)})"


def table_runs(st: Study, point: str, extra: int = 0):
    """Section 5: the nonlinear paper run at ``point`` with each controller."""
    heavy = point == "heavy"
    cols = ["controller", "status", "ITAE Δω"] + (["peak |Δω|"] if heavy else []) + [
        "peak |Δδ| °", "settling s", "ζ response", "ζ_EM eig", "time at limit %"] + (
        ["peak u_cmd"] if heavy else [])
    rows = []
    sc = S.paper_nonlinear_heavy()
    for name, key in RUNS:
        r = st.run(point, key)
        label = _label(st, point, name, key)
        if r.status != "ok":
            rows.append([label, f"{r.status.replace('_', ' ')} at {_f(r.t[-1], 1, extra)} s"]
                        + ["–"] * (len(cols) - 2))
            continue
        m = r.metrics
        after = r.t >= last_event_time(sc, P0.f0)
        star = "*" if "extrapolated" in settling_time(r.t[after], r.y["delta"][after])[1] else ""
        row = [label, "ok", _f(m["itae_omega"], 3, extra)]
        row += [_f(m["peak_domega"], 4, extra)] if heavy else []
        row += [_f(m["peak_ddelta_deg"], 1, extra), _f(m["settling_time_s"], 1, extra) + star,
                _f(m["zeta_est"], 2, extra), _f(m["zeta_em_cl"], 3, extra),
                _f(m["time_at_limit_pct"], 1, extra)]
        row += [_f(m["peak_u_cmd"], 3, extra)] if heavy else []
        rows.append(row)
    return cols, rows


def _pair_name(p) -> str:
    pss = " (PSS)" if p.input == "Upss" and p.output in ("omega", "Pe") else ""
    return f"{SYM.get(p.output, p.output)} → {SYM.get(p.input, p.input)}{pss}"


def table_best(st: Study, extra: int = 0):
    cols = ["place", "pair", "run", "ITAE Δω", "at limit", "ζ here / worst neighbour", "cost"]
    rows = []
    for p in st.best.ranking:
        if p.stage != "simulated":
            continue
        z = f"{_f(p.zeta_design, 2, extra)} / {_f(p.zeta_neighbours, 2, extra)}"
        if p.status == "ok":
            rows.append([str(p.place), _pair_name(p), "ok", _f(p.itae, 3, extra),
                         f"{_f(p.time_at_limit_pct, 0, extra)} %", z, _f(p.cost, 3, extra)])
        else:
            rows.append([str(p.place), _pair_name(p), f"{p.status.replace('_', ' ')} at "
                         f"{_f(p.t_end, 1, extra)} s", "–", "–", "–", "–"])
    return cols, rows


EXTRA = 3       # digits beyond the doc's when the model's cell is compared


def test_table_anti_windup(st):
    _check_table("antiwindup", *table_antiwindup(st, EXTRA))


def test_table_best_damping_of_every_pair(st):
    _check_table("pairs", *table_pairs(st, EXTRA))


@pytest.mark.parametrize("point", ["heavy", "light"])
def test_table_nonlinear_paper_run(st, point):
    _check_table(point, *table_runs(st, point, EXTRA))


def test_table_best_pair(st):
    _check_table("bestpair", *table_best(st, EXTRA))


# ---------------------------------------------------------------- section 1: actuators

def test_actuator_prose(st):
    _prose("M_max = 2/√3 = 1.1547")
    assert P0.M_max == pytest.approx(2 / math.sqrt(3)) and _close("1.1547", P0.M_max)
    _prose("(down-headroom ≥ 0.45)")
    for op in st.op.values():
        for m in ("M1", "M2"):
            assert act.headroom(op, m)[0] >= 0.45 > 0.1          # a controller's ±0.1 never reaches it
    _prose("At HEAVY: δ2 ± 0.048 rad.")
    down, up = act.headroom(st.op["heavy"], "delta2")
    assert down == pytest.approx(up) and _close("0.048", up)
    _prose("(HEAVY 1.2 + j0.4 has \\|S\\| = 1.26)")
    assert (om.HEAVY.Pw, om.HEAVY.Qw) == (1.2, 0.4) and _close("1.26", math.hypot(1.2, 0.4))
    assert math.hypot(1.2, 0.4) < act.S_WIND
    assert act.headroom(st.op["heavy"], "Pw") == (pytest.approx(st.op["heavy"].u["Pw"]), 0.0)
    _prose("Qw has a zero residue with the constant-power farm anyway.")
    with pytest.raises(ValueError):
        em_residue(st.lin["heavy"], "Qw", "delta")


def test_m2_headroom_and_its_warning(st):
    _prose("M2 sits at 1.127 (light) / 1.133 (heavy): **0.028 / 0.021 of upward room**")
    for point, v, up in (("light", "1.127", "0.028"), ("heavy", "1.133", "0.021")):
        op = st.op[point]
        assert _close(v, op.u["M2"]) and _close(up, act.headroom(op, "M2")[1])
        assert act.headroom(op, "M2")[1] < act.NEAR_ZERO * 0.1            # so the warning speaks
    msg = act.headroom_warning(st.op["heavy"], "M2")
    for frag in ("M2 = 1.133 at this operating point can move up by only 0.0215",
                 "a controller on it will sit at that limit and damp only in the other direction."):
        _prose(frag)
        assert frag in msg
    assert act.headroom_warning(st.op["heavy"], "M2", -0.04, 0.04) is None   # 0.0215 ≥ half of 0.04


def test_anti_windup_prose(st):
    _prose("Tt = 0.5 s.")
    _prose("the fast stage states (T1, T2 ≤ 1 s) are left alone")
    for point in st.op:
        c = st.design(point, "residue", "M2", "delta")
        assert c.Tt == 0.5 and c.Tw == 10.0 and max(max(s) for s in c.stage_list) <= 1.0
    _prose("with a naive clip the command stays beyond the limit for seconds")
    for point in st.op:                             # longer, and later, at the limit without it
        naive, aw = (st.run(point, ("residue", "M2", "delta"), a) for a in (False, True))
        assert naive.metrics["time_at_limit_s"] > aw.metrics["time_at_limit_s"] + 0.5
        assert _last_at_limit(naive) > _last_at_limit(aw) and _last_at_limit(naive) > 10.0


def test_stated_choices_are_the_code_s(st):
    """Choices and definitions the doc states (not model results): the doc and the code agree."""
    import inspect

    from owpp_model.best_pair import neighbours
    from owpp_model.controllers import tuning as T
    from owpp_model.metrics import SETTLING_BAND

    assert (act.M_MIN, act.I_MARGIN, act.S_WIND, act.NEAR_ZERO) == (0.5, 0.3, 1.5, 0.5)
    assert (act.UPSS_MIN, act.UPSS_MAX) == (-0.05, 0.1)
    assert (T.T_MIN, T.T_MAX, T.CAP_MARGIN, T.EFFORT_WEIGHT) == (0.01, 5.0, 0.005, 1e-3)
    assert (T.W_GRID[0], T.W_GRID[-1]) == (pytest.approx(0.05), pytest.approx(200.0))
    assert {k: T.Y_REF[k] for k in ("delta", "omega", "Pe", "Vt")} == {
        "delta": 0.01, "omega": 1e-4, "Pe": 0.01, "Vt": 0.004}
    assert inspect.signature(tune_lead_lag).parameters["max_evals"].default == 400
    assert inspect.signature(tune_lead_lag).parameters["Tw"].default == 10.0
    assert SETTLING_BAND == 0.02
    sig = inspect.signature(best_pair).parameters
    assert (sig["n_design"].default, sig["n_simulate"].default, sig["zeta"].default) == (6, 6, 0.15)
    nb = inspect.signature(neighbours).parameters
    assert (nb["dP"].default, nb["dPw"].default) == (0.05, 0.1)
    pss = st.design("heavy", "pss", "Upss", "omega")
    assert (pss.u_min, pss.u_max, pss.Tw) == (-0.05, 0.1, 10.0)


# ---------------------------------------------------------------- section 2: the optimiser

def test_optimiser_definitions_and_screen_size(st):
    from owpp_model.controllers import tuning as T

    _prose("(|ratio| ≤ 20, ±65° per stage)")
    assert ALPHA_MAX == 20 and round(math.degrees(math.asin((ALPHA_MAX - 1) / (ALPHA_MAX + 1)))) == 65
    _prose("For Vt→M2 that is 0.1/0.004 = 25.")
    assert default_gain_max("Vt", -0.1, 0.1) == pytest.approx(25.0)
    assert P0.f0 * T.Y_REF["omega"] == pytest.approx(0.005)                    # 1e-4 pu = 0.005 Hz
    _prose("≈ 400 closed-loop eigenvalue evaluations (396)")
    lin = st.lin["light"]
    prob = T._Problem([lin], "M2", "Vt", 10.0, 25.0)
    T._screen(prob, *em_residue(lin, "M2", "Vt"))
    assert prob.n_eval == 396


def test_the_issue_check(st):
    _prose("gives ζ_min **0.257 at light**")
    _prose("and **0.137 at heavy**")
    _prose("this model's `om.HEAVY` gives 0.137 with two independent computations")
    ll = om.LeadLagController("M2", "Vt", 20.0, 10.0, 0.1, 0.316)
    assert ll.T1 < ll.T2                                                          # lag stages
    assert _close("0.257", _zmin(st.lin["light"], ll)[0])
    assert _close("0.137", _zmin(st.lin["heavy"], ll)[0])


def test_vt_m2_optimised(st):
    _prose("ζ_min 0.301 at light (K = 19.6, stages (0.105, 0.330), (0.111, 0.362) s: lags) and "
           "0.294 at heavy (K = 25.3), robust over both points 0.199. "
           "The residue design reaches −0.097 / −0.070.")
    lc, hc = st.design("light", "optimised", "M2", "Vt"), st.design("heavy", "optimised", "M2", "Vt")
    assert _close("0.301", _zmin(st.lin["light"], lc)[0]) and _close("19.6", lc.K)
    for (t1, t2), (d1, d2) in zip(lc.stage_list, (("0.105", "0.330"), ("0.111", "0.362")), strict=True):
        assert _close(d1, t1) and _close(d2, t2) and t1 < t2
    assert _close("0.294", _zmin(st.lin["heavy"], hc)[0]) and _close("25.3", hc.K)
    rob = tune_lead_lag([st.lin["light"], st.lin["heavy"]], "M2", "Vt")
    assert _close("0.199", rob.design["zeta_min"])
    assert _close("-0.097", st.design("light", "residue", "M2", "Vt").design["zeta_min"])
    assert _close("-0.070", st.design("heavy", "residue", "M2", "Vt").design["zeta_min"])
    assert "0.3 s aim" not in _text() and "benchmarks/bench_simulate.py" in _text()


def test_pair_table_prose(st):
    assert {i for i in om.CONTROL_INPUTS} - {i for i, _ in st.acting_pairs} == {"M1", "delta1", "Qw"}
    _prose("at light Vt→Pw, Vt→Upss (the AVR loop itself), Qhvdc→M2 and Qhvdc→Pw, at heavy "
           "Vt→Pw and Vt→Upss")
    neg = {p: {(o, i) for i, o in st.acting_pairs if i in PAIR_INPUTS
               and st.design(p, "optimised", i, o).design["zeta_min"] < 0} for p in st.op}
    assert neg["light"] == {("Vt", "Pw"), ("Vt", "Upss"), ("Qhvdc", "M2"), ("Qhvdc", "Pw")}
    assert neg["heavy"] == {("Vt", "Pw"), ("Vt", "Upss")}
    _prose("ζ = 1.000 means every closed-loop mode is real")
    n = 0
    for p in st.op:
        for i, o in st.acting_pairs:
            c = st.design(p, "optimised", i, o) if i in PAIR_INPUTS else None
            if c is not None and c.design["zeta_min"] >= 0.9995:
                ev = _zmin(st.lin[p], c)[1]
                assert np.all(np.abs(ev.imag) <= 1e-9 * np.abs(ev)), (p, i, o)
                n += 1
    assert n >= 5


# ---------------------------------------------------------------- sections 4-5: metrics and runs

def test_open_loop_em_mode_is_unstable_and_the_scenario(st):
    _prose("the open loop at both Table 1 points has Re λ_EM > 0")
    for lin in st.lin.values():
        assert em_residue(lin, "M2", "delta")[0].real > 0
    _prose("ΔPm = 0.05 pu at 0 s, a 7-cycle fault at the infinite bus at 10 s")
    step, fault = S.paper_nonlinear_heavy().events
    assert (step.t, step.input, step.value) == (0.0, "Pm", 0.05)
    assert (fault.t, fault.location, fault.cycles) == (10.0, "infinite_bus", 7.0)


def _upper_share(r) -> float:
    clipped = np.abs(r.u_cmd - r.u) > 1e-9
    return float(np.mean(r.u[clipped] > 0))


def test_reading_of_the_runs(st):
    m = {(p, k): st.run(p, key).metrics for p in st.op for k, (_, key) in enumerate(RUNS) if k}
    at_target = (1, 2, 3, 7)                       # PSS Δω, PSS Pe, δ→M2 residue, Vt→M2 design_lead_lag
    for p in st.op:
        assert min(at_target, key=lambda k: m[p, k]["itae_omega"]) == 1
    _prose("(heavy ITAE 0.077 vs 0.121 for the δ→M2 lead-lag, which spends 20 % of the run at a "
           "limit, mostly M2's upper one)")
    assert _close("0.077", m["heavy", 1]["itae_omega"]) and _close("0.121", m["heavy", 3]["itae_omega"])
    assert round(m["heavy", 3]["time_at_limit_pct"]) == 20
    assert _upper_share(st.run("heavy", RUNS[3][1])) > 0.5
    _prose("matches the PSS at heavy (0.078) and beats it at light (0.045)")
    assert _close("0.078", m["heavy", 4]["itae_omega"]) and _close("0.045", m["light", 4]["itae_omega"])
    assert m["light", 4]["itae_omega"] < m["light", 1]["itae_omega"]
    _prose("that costs actuator range in the nonlinear run (section 5)")
    for p in st.op:                                   # overdamping with more gain, more time at limit
        assert m[p, 4]["time_at_limit_pct"] > m[p, 3]["time_at_limit_pct"]
        assert m[p, 4]["zeta_em_cl"] > 0.6 and abs(st.design(p, "optimised", "M2", "delta").K) > abs(
            st.design(p, "residue", "M2", "delta").K)
    _prose("at the price of 14–29 % of the run at the limit")
    assert [round(m[p, 4]["time_at_limit_pct"]) for p in ("light", "heavy")] == [14, 29]
    _prose("damps the linear model (ζ 0.29–0.30) and rides through the fault, but its command is "
           "clipped for 42–49 % of the run, about half of that time at M2's 0.02–0.03 of upward room, "
           "so its response damping is only 0.02–0.04")
    assert [round(m[p, 6]["zeta_em_cl"], 2) for p in ("heavy", "light")] == [0.29, 0.30]
    assert [round(m[p, 6]["time_at_limit_pct"]) for p in ("light", "heavy")] == [42, 49]
    assert all(0.4 < _upper_share(st.run(p, RUNS[6][1])) < 0.6 for p in st.op)
    assert [round(m[p, 6]["zeta_est"], 2) for p in ("light", "heavy")] == [0.02, 0.04]


# ---------------------------------------------------------------- section 6: best pair

def test_best_pair_prose(st, monkeypatch):
    from owpp_model.controllers.tuning import _Problem

    _prose("the best ζ_min of 24 closed-loop evaluations")
    calls = []
    monkeypatch.setattr(_Problem, "cost_gains", lambda self, stages, gains, f=_Problem.cost_gains:
                        calls.append(len(gains)) or f(self, stages, gains))
    from owpp_model.controllers.tuning import screen_lead_lag
    screen_lead_lag(st.lin["heavy"], "M2", "delta")
    assert sum(calls) == 24
    monkeypatch.undo()
    _prose("(with `n_simulate=3` the heavy pick is Δω→δ2, cost 0.079; with all six it is Vm→δ2, cost 0.075)")
    for r, pair, cost in ((st.best3, ("omega", "delta2"), "0.079"), (st.best, ("Vm", "delta2"), "0.075")):
        assert (r.pick.output, r.pick.input) == pair and _close(cost, r.pick.cost)
    assert st.best3.pick.cost > st.best.pick.cost                  # fewer simulated missed the best
    _prose("against 396 in the screen of `tune_lead_lag` alone")
    for p in st.best.ranking:                                       # the cost formula, recomputed
        if p.stage == "simulated" and p.status == "ok":
            short = max(0.0, 0.15 - min(p.zeta_design, p.zeta_neighbours)) / 0.15
            assert p.cost == pytest.approx(p.itae * (1 + p.time_at_limit_pct / 100) * (1 + short))
    _prose("with I_MARGIN = 0.1 instead of 0.3 the PSS on speed comes first")
    monkeypatch.setattr(act, "I_MARGIN", 0.1)
    tight = best_pair(st.op["heavy"], S.paper_nonlinear_heavy(), lin=st.lin["heavy"])
    assert (tight.pick.output, tight.pick.input) == ("omega", "Upss")


# ---------------------------------------------------------------- nothing left unchecked

DEFINITIONS = {11, 1, 4, 6, 0, 2, 3, 5, 10, 20, 200, 400, 12.5, 421.5, 0.1, 0.5, 0.9, 0.01, 0.05,
               1e-4, 0.005, 0.004, 0.001, 0.316, 0.170, 0.15}
"""Numbers of the prose that are not model results: issue 11 items 1-4 and 6, 'Table 1', section
numbers, Kundur §12.5 and IEEE 421.5, the controller limits ±0.1 and the PSS's −0.05/+0.1, Tw = 10 s,
NEAR_ZERO = 0.5, the time-constant clip [0.01, 5] s, the 0.05–200 rad/s grid, the Y_REF values
(0.01, 1e-4 = 0.005 Hz, 0.004), the screen's 1–3 stages, ratios 0.1…10 at 0.5/1/2·|λ| and 0.9·gain_max,
400 Nelder-Mead evaluations, the cap's 0.005 and 0.001, the issue's K = 20, T1 = 0.1, T2 = 0.316 and
its quoted 0.170, the target 0.15, the neighbours P ± 0.05 / Pw ± 0.1, the cost formula's 1 and 0,
and the run times marked as measured on a 2-core machine (1–2 s). Each is checked in
:func:`test_stated_choices_are_the_code_s` where it is a setting of the code."""


def test_every_number_of_the_doc_is_checked():
    """Outside the tables, every number of the doc is inside a sentence this file checks, or a definition."""
    import ast

    src = Path(__file__).read_text()
    checked = [n.value for n in ast.walk(ast.parse(src))
               if isinstance(n, ast.Constant) and isinstance(n.value, str) and len(n.value) > 12]
    text = " ".join(ln for ln in _text().splitlines() if not ln.startswith("|"))
    text = " ".join(text.split())
    for frag in sorted(checked, key=len, reverse=True):
        text = text.replace(frag, " ")
    left = [v for v in _nums(text) if abs(v) not in DEFINITIONS]
    assert not left, f"numbers of docs/control.md that no test computes: {left}"


if __name__ == "__main__":
    s = Study()
    for key, fn in (("antiwindup", table_antiwindup), ("pairs", table_pairs),
                    ("heavy", lambda s: table_runs(s, "heavy")), ("light", lambda s: table_runs(s, "light")),
                    ("bestpair", table_best)):
        cols, rows = fn(s)
        print(f"<!-- control:{key} -->\n")
        print("| " + " | ".join(c.replace("|", "\\|") for c in cols) + " |")
        print("|" + "---|" * len(cols))
        for r in rows:
            print("| " + " | ".join(c.replace("|", "\\|") for c in r) + " |")
        print()
