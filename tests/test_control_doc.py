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
import os
import re
from functools import cached_property
from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model.controllers import design_pss
from owpp_model.controllers.best_pair import best_pair
from owpp_model.controllers.lead_lag.controller import closed_loop_A, em_residue
from owpp_model.controllers.lead_lag.tuning import ALPHA_MAX, default_gain_max, tune_lead_lag
from owpp_model.controllers.sampled_loop import sampled_loop
from owpp_model.model import actuators as act
from owpp_model.simulation import scenarios as S
from owpp_model.simulation.metrics import settling_time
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


def _zmin(lin, ctrl, Td: float | None = None) -> tuple[float, np.ndarray]:
    """ζ_min and eigenvalues (ln z / Ts, 1/s) of the sampled, delayed loop that runs, built
    independently of the library with python-control: the plant held by c2d(zoh), its output
    measured with the previous input (the feed-through one sample late, as the simulators
    measure), z^-n of delay (``Td``, default the controller's), the controller's Tustin c2d,
    positive feedback."""
    import control

    i, j = lin.input_index(ctrl.input), lin.output_index(ctrl.output)
    P = control.c2d(control.ss(lin.A, lin.B[:, [i]], lin.C[[j], :], 0.0), ctrl.Ts, "zoh")
    hold = control.ss([[0.0]], [[1.0]], [[lin.D[j, i]]], 0.0, ctrl.Ts)      # d u(k-1)
    G = control.parallel(P, hold)
    H = control.c2d(control.ss(*ctrl.continuous_ss()), ctrl.Ts, "tustin")
    nd = round((ctrl.Td if Td is None else Td) / ctrl.Ts)
    if nd:
        H = H * control.tf([1.0], [1.0] + [0.0] * nd, ctrl.Ts)
    z = control.feedback(G, H, sign=+1).poles().astype(complex)
    ev = (np.log(np.maximum(np.abs(z), 1e-300)) + 1j * np.angle(z)) / ctrl.Ts   # z = 0: ζ = 1
    return float(np.min(-ev.real / np.abs(ev))), ev


def _zmin_continuous(lin, ctrl) -> tuple[float, np.ndarray]:
    """ζ_min and eigenvalues of the continuous, undelayed idealisation of the loop (1/s)."""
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


BOUND_TAGS = (("lead ratio", "ratio"), ("lag ratio", "ratio"), ("T1 =", "T"), ("T2 =", "T"),
              ("peak gain", "gain"))


def _bound_tags(sentences: list[str]) -> str:
    """Short tags of ``design["at_bounds"]``: ratio (a stage at ALPHA_MAX), T (a time constant at
    T_MIN or T_MAX), gain (the peak gain within 2 % of its bound); '–' for none."""
    tags = []
    for s in sentences:
        tag = next(t for frag, t in BOUND_TAGS if frag in s)
        if tag not in tags:
            tags.append(tag)
    return ", ".join(tags) if tags else "–"


def table_pairs(st: Study, extra: int = 0):
    cols = ["output → input", "Td ms", "light: residue ζ_min", "light: optimised ζ_min (K, stages)",
            "light: continuous ζ_min of the optimised", "heavy: residue ζ_min", "heavy: optimised ζ_min",
            "heavy: continuous ζ_min of the optimised", "on a bound (light / heavy)"]
    rows = []
    for inp, out in st.acting_pairs:
        if inp not in PAIR_INPUTS:
            continue
        row = [f"{out} → {inp}", _ms(st.design("light", "optimised", inp, out).Td)]
        bounds = []
        for point in ("light", "heavy"):
            res = st.design(point, "residue", inp, out).design["zeta_min"]
            opt = st.design(point, "optimised", inp, out)
            o = _f(opt.design["zeta_min"], 3, extra)
            if point == "light":
                o += f" ({_g(opt.K, extra)}, {len(opt.stage_list)})"
            row += [_f(res, 3, extra), o, _f(_zmin_continuous(st.lin[point], opt)[0], 3, extra)]
            bounds.append(_bound_tags(opt.design["at_bounds"]))
        rows.append(row + [" / ".join(bounds)])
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


def _zeta_em_continuous(lin, c) -> float:
    from owpp_model.controllers.lead_lag.controller import continuous_loop

    em = continuous_loop(lin, c)[0]
    return -em.real / abs(em)


def table_runs(st: Study, point: str, extra: int = 0):
    """Section 5: the nonlinear paper run at ``point`` with each controller."""
    heavy = point == "heavy"
    cols = ["controller", "status", "ITAE Δω"] + (["peak |Δω|"] if heavy else []) + [
        "peak |Δδ| °", "settling s", "ζ response", "ζ_EM sampled", "ζ_EM continuous",
        "time at limit %"] + (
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
                _f(_zeta_em_continuous(st.lin[point], st.design(point, *key)), 3, extra),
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


# ---------------------------------------------------------------- the loop that runs, margins, bounds

LOOPS = [("PSS Δω", ("pss", "Upss", "omega")), ("PSS Pe", ("pss", "Upss", "Pe")),
         ("δ→M2 residue", ("residue", "M2", "delta")), ("δ→M2 optimised", ("optimised", "M2", "delta")),
         ("Δω→M2", ("design", "M2", "omega")), ("δ→δ2", ("design", "delta2", "delta")),
         ("Δω→δ2", ("design", "delta2", "omega")), ("Pe→M2", ("design", "M2", "Pe")),
         ("Pe→δ2", ("design", "delta2", "Pe")), ("Vm→δ2", ("design", "delta2", "Vm")),
         ("Vt→M2 residue", ("residue", "M2", "Vt")), ("Vt→M2 optimised", ("optimised", "M2", "Vt")),
         ("Vt→M2 `design_lead_lag`", ("design", "M2", "Vt"))]
"""The designed loops of sections 2 and 4 ('design': ``design_lead_lag`` as the dashboard and
``best_pair`` design, optimiser when the residue design misses)."""

OLD = {
    ("light", "Vt→M2 optimised"): ("M2", "Vt", 19.566348282412186, (
        (0.10450286291259292, 0.33030230721454956), (0.11144133080355097, 0.3623393335445463))),
    ("heavy", "Vt→M2 optimised"): ("M2", "Vt", 25.33192722111471, (
        (0.12367697935867042, 0.4381484449537018), (0.12026803430701569, 0.3973961187128053))),
    ("light", "Vt→M2 `design_lead_lag`"): ("M2", "Vt", 16.423417416650544, (
        (0.10762870606921959, 0.28578036903591775), (0.0856599568406366, 0.27829245924729157))),
    ("heavy", "Vt→M2 `design_lead_lag`"): ("M2", "Vt", 17.643732738846168, (
        (0.05313680932390757, 0.2615159703959155), (0.045500798229463416, 0.3164701052346866))),
    ("light", "Vm→δ2 `design_lead_lag`"): ("delta2", "Vm", 0.18980543153350007, (
        (1.0664910878065526, 0.1505427896368351), (1.0664910878065526, 0.1505427896368351))),
    ("light", "δ→M2 optimised"): ("M2", "delta", -0.39719291735166284, (
        (0.9026927549561113, 0.04513463774780557),)),
    ("heavy", "δ→M2 optimised"): ("M2", "delta", -0.49402212772179693, (
        (1.2265660753411134, 0.06140949624035252),)),
    ("heavy", "Pe→M2 optimised"): ("M2", "Pe", 10.690224438562671, (
        (0.1388261741740955, 0.5030758554230655), (0.057473154974301124, 1.1494630994860222))),
    ("heavy", "Pe→δ2 optimised"): ("delta2", "Pe", 4.372946934300147, (
        (0.30840395989346825, 0.7178272269487099), (0.12511623750970305, 1.3092315681888116))),
}
"""The controllers the issue's figures were computed with: the designs of commit 614ec4c (made on
the continuous loop, SkylakeX kernels), given here as explicit parameters (inputs, not results)."""


REVIEWER = [("light", "Vt→M2 optimised"), ("heavy", "Vt→M2 optimised"), ("light", "Vt→M2 `design_lead_lag`"),
            ("heavy", "Vt→M2 `design_lead_lag`"), ("light", "Vm→δ2 `design_lead_lag`"),
            ("light", "δ→M2 optimised"), ("heavy", "δ→M2 optimised")]
"""The rows of the table of the issue's figures (section 2)."""


def _old(point: str, name: str, Td: float = 0.0) -> om.LeadLagController:
    inp, out, K, stages = OLD[point, name]
    return om.LeadLagController(inp, out, K, 10.0, *stages[0], stages=stages, Td=Td)


def _with_delay(c, Td: float):
    d = dataclasses.replace(c, Td=Td)
    d.design = c.design
    return d


def _feedthrough(lin, c) -> float:
    return float(lin.D[lin.output_index(c.output), lin.input_index(c.input)])


def _ms(x: float) -> str:
    return f"{round(x * 1e3):d}"


def table_loop(st: Study, point: str, extra: int = 0):
    """Section 2: continuous ζ_min against the sampled loop's at 0 / 10 / 20 ms of delay."""
    cols = ["controller", "d", "default Td ms", "continuous ζ_min", "sampled ζ_min, Td = 0",
            "Td = 10 ms", "Td = 20 ms", "sampled ζ_EM at default Td"]
    rows = []
    lin = st.lin[point]
    for name, key in LOOPS:
        c = st.design(point, *key)
        row = [_label(st, point, name, key), _f(_feedthrough(lin, c), 3, extra), _ms(c.Td),
               _f(_zmin_continuous(lin, c)[0], 3, extra)]
        row += [_f(_zmin(lin, c, Td)[0], 3, extra) for Td in (0.0, 0.01, 0.02)]
        row += [_f(sampled_loop(lin, c).zeta_em, 3, extra)]
        rows.append(row)
    return cols, rows


def table_reviewer(st: Study, extra: int = 0):
    """Section 2: the issue's controllers (designed on the continuous loop) in the loop that runs."""
    cols = ["controller of 614ec4c", "point", "continuous ζ_min", "sampled ζ_min, Td = 0",
            "Td = 10 ms", "Td = 20 ms"]
    rows = []
    for (point, name) in REVIEWER:
        c, lin = _old(point, name), st.lin[point]
        label = f"{name} (K = {c.K:.3g}, {_stage_word(c)})"
        rows.append([label, point, _f(_zmin_continuous(lin, c)[0], 3, extra)]
                    + [_f(_zmin(lin, c, Td)[0], 3, extra) for Td in (0.0, 0.01, 0.02)])
    return cols, rows


SMALL = S.Scenario((S.Step(0.0, "Pm", 1e-4),), t_end=20.0, name="small Pm step")
"""A ΔPm = 1e-4 pu step: small enough that no limit acts (checked)."""

DECAY = [("issue's Vt→M2 optimised", "light", ("old", "Vt→M2 optimised", 0.0)),
         ("issue's Vt→M2 optimised", "light", ("old", "Vt→M2 optimised", 0.01)),
         ("issue's Vt→M2 `design_lead_lag`", "heavy", ("old", "Vt→M2 `design_lead_lag`", 0.0)),
         ("δ→M2 residue", "light", ("residue", "M2", "delta")),
         ("δ→M2 residue", "heavy", ("residue", "M2", "delta"))]
"""Loops of the small-step comparison: ("old", name, Td) is a controller of :data:`OLD`."""


def _decay_run(st: Study, point: str, key):
    k = ("decay", point, key)
    if k not in st._r:
        c = _old(point, key[1], key[2]) if key[0] == "old" else st.design(point, *key)
        st._r[k] = (c, om.simulate(st.op[point], SMALL, c))
    return st._r[k]


def _identified_em(r, near: complex) -> complex:
    from modal_fit import matrix_pencil

    keep = r.t >= 1.0
    lam, _ = matrix_pencil(r.y["omega"][keep][::5], 5 * (r.t[1] - r.t[0]), 14)
    return complex(lam[np.argmin(np.abs(lam - near))])


def table_decay(st: Study, extra: int = 0):
    """Section 2: decay rate of the EM swing after a small Pm step, run against predictions."""
    from owpp_model.controllers.lead_lag.controller import continuous_loop

    cols = ["controller", "point", "Td ms", "decay in the nonlinear run 1/s",
            "sampled prediction 1/s", "continuous prediction 1/s"]
    rows = []
    for name, point, key in DECAY:
        c, r = _decay_run(st, point, key)
        em = sampled_loop(st.lin[point], c).em
        rows.append([name, point, _ms(c.Td), _f(_identified_em(r, em).real, 3, extra),
                     _f(em.real, 3, extra), _f(continuous_loop(st.lin[point], c)[0].real, 3, extra)])
    return cols, rows


def _margin_tags(m) -> str:
    tags = []
    for sentence in m.missed:
        for start, tag in (("gain margin +", "GM up"), ("gain reduction", "GM down"),
                           ("phase margin", "PM"), ("delay margin", "DM"), ("the sampled", "unstable")):
            if sentence.startswith(start):
                tags.append(tag)
    assert len(tags) == len(m.missed), m.missed
    return ", ".join(tags) if tags else "none"


def _db(x: float, extra: int) -> str:
    return "∞" if x == math.inf else "−∞" if x == -math.inf else _f(x, 1, extra)


def table_margins(st: Study, extra: int = 0):
    """Section 5: gain, phase and delay margins of each designed loop, broken at the actuator."""
    from owpp_model.controllers.margins import loop_margins

    cols = ["controller", "point", "GM up dB", "GM down dB", "PM °", "crossover rad/s", "DM ms",
            "floors missed"]
    rows = []
    for point in ("light", "heavy"):
        for name, key in LOOPS:
            c = st.design(point, *key)
            m = loop_margins(st.lin[point], c)
            dm = "∞" if m.dm_s == math.inf else _f(m.dm_s * 1e3, 0, extra)
            rows.append([_label(st, point, name, key), point, _db(m.gm_up_db, extra),
                         _db(m.gm_down_db, extra), _f(m.pm_deg, 0, extra),
                         _f(m.crossover_rad_s, 2, extra), dm, _margin_tags(m)])
    return cols, rows


BLAS_CORES = ("SkylakeX", "Haswell", "Sandybridge", "Nehalem", "Katmai")
"""The OpenBLAS core types the kernel spread was measured with (benchmarks/blas_spread.py)."""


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
    _prose("the stage states (T1, T2 at least nine times faster than Tw) are left alone")
    for point in st.op:
        c = st.design(point, "residue", "M2", "delta")
        assert c.Tt == 0.5 and c.Tw == 10.0 and c.Tw / max(max(s) for s in c.stage_list) >= 9.0
    _prose("with a naive clip the command stays beyond the limit for seconds")
    for point in st.op:                             # longer, and later, at the limit without it
        naive, aw = (st.run(point, ("residue", "M2", "delta"), a) for a in (False, True))
        assert naive.metrics["time_at_limit_s"] > aw.metrics["time_at_limit_s"] + 0.5
        assert _last_at_limit(naive) > _last_at_limit(aw) and _last_at_limit(naive) > 10.0


def test_stated_choices_are_the_code_s(st):
    """Choices and definitions the doc states (not model results): the doc and the code agree."""
    import inspect

    from owpp_model.controllers.best_pair import neighbours
    from owpp_model.controllers.lead_lag import tuning as T
    from owpp_model.simulation.metrics import SETTLING_BAND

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
    from owpp_model.controllers.lead_lag import tuning as T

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


def test_table_loop_that_runs(st):
    for point in ("light", "heavy"):
        _check_table(f"loop-{point}", *table_loop(st, point, EXTRA))


def test_table_the_issue_s_controllers(st):
    _check_table("reviewer", *table_reviewer(st, EXTRA))


def test_table_small_step_decay(st):
    _check_table("decay", *table_decay(st, EXTRA))


def test_table_margins(st):
    _check_table("margins", *table_margins(st, EXTRA))


# ---------------------------------------------------------------- section 2: the loop that runs

def test_the_sampled_loop_is_python_control_s(st):
    """Every sampled ζ_min of the loop tables: the library's loop and python-control's agree."""
    for point in st.op:
        for _, key in LOOPS:
            c = st.design(point, *key)
            assert c.Ts == 0.01
            for Td in (0.0, 0.01, 0.02):
                assert sampled_loop(st.lin[point], c, Td=Td).zeta_min == pytest.approx(
                    _zmin(st.lin[point], c, Td)[0], abs=1e-6), (point, key, Td)
            assert c.design["zeta_min"] == pytest.approx(_zmin(st.lin[point], c)[0], abs=1e-6)


def test_loop_choices_stated(st):
    from owpp_model.controllers import sampled_loop as SL

    _prose("`REMOTE_DELAY_S` = 20 ms elsewhere — one reporting frame of a PMU at 50 frames/s plus a "
           "fast link (IEEE C37.118; wide-area damping studies use 20–100 ms)")
    assert SL.REMOTE_DELAY_S == 0.02 == 1 / 50
    _, rows = marked_table(_text(), "**Default delays**")
    names = {"δ": "delta", "Δω": "omega", "δ2": "delta2", "δ1": "delta1"}
    sites = {"generator": "generator", "onshore converter (PCC)": "PCC", "offshore converter": "offshore"}
    sig, acts = {}, {}
    for site, signals, actuators in rows:
        for x in signals.split(", "):
            sig[names.get(x, x)] = sites[site]
        for x in actuators.split(", "):
            acts[names.get(x, x)] = sites[site]
    assert sig == SL.SIGNAL_SITE
    assert acts == {k: v for k, v in SL.ACTUATOR_SITE.items() if k in om.CONTROL_INPUTS}
    _prose("So the PSS (Δω or Pe → Upss) and Vm, Vdc, Phvdc, Qhvdc → M2, δ2 have no delay; δ, Δω, Pe, "
           "Vt → M2, δ2 (a generator signal sent to the converter station) have 20 ms.")
    for o in ("omega", "Pe"):
        assert SL.default_delay("Upss", o) == 0.0
    for o in ("Vm", "Vdc", "Phvdc", "Qhvdc", "delta", "omega", "Pe", "Vt"):
        for i in ("M2", "delta2"):
            assert SL.default_delay(i, o) == (0.0 if o in ("Vm", "Vdc", "Phvdc", "Qhvdc") else 0.02)
    _prose("(16 equal steps, a step halved while the nearest eigenvalue is not clearly, by a factor 0.5, "
           "nearer than the next, down to 1/4096; `follow_branch`)")
    assert (SL.CONTINUATION_STEPS, SL.AMBIGUITY, SL.MIN_STEP) == (16, 0.5, 1 / 4096)
    _prose("at light only Vt→M2 optimised, at heavy δ→M2 optimised and Vt→M2 optimised")
    crossing = {p: [n for n, key in LOOPS if st.design(p, *key).design["em_crossing"]] for p in st.op}
    assert crossing == {"light": ["Vt→M2 optimised"], "heavy": ["δ→M2 optimised", "Vt→M2 optimised"]}
    _prose("(`loop_lag` = exp(−λ(Td + Ts/2)) in the phase it gives the stages)")


def _loop_cells(st, point):
    return {n: [float(x) for x in r[3:8]] for (n, _), r in zip(LOOPS, table_loop(st, point, EXTRA)[1],
                                                             strict=True)}


def test_loop_table_prose(st):
    _prose("The loops at the target with d = 0 (δ, Δω, the PSS) change by at most 0.01 between 0 and 20 ms.")
    for p in st.op:
        cells = _loop_cells(st, p)
        for name, key in LOOPS:
            c = st.design(p, *key)
            if _feedthrough(st.lin[p], c) == 0.0 and name != "δ→M2 optimised":
                assert abs(cells[name][1] - cells[name][3]) <= 0.01, (p, name)
                assert key[2] in ("delta", "omega", "Pe") and (key[2] != "Pe" or key[1] == "Upss")
    _prose("Vm→δ2, designed for no delay, loses a third (light) to a half (heavy) of its damping with 20 ms.")
    for p, lo, hi in (("light", 0.3, 0.4), ("heavy", 0.4, 0.55)):
        z = _loop_cells(st, p)["Vm→δ2"]
        assert st.design(p, "design", "delta2", "Vm").Td == 0.0
        assert lo < 1 - z[3] / z[1] < hi


def test_the_issue_s_figures(st):
    _prose("Vt→M2 optimised 0.301 → 0.087 (light) and 0.294 → 0.096 (heavy), with one more sample of "
           "delay 0.042 / 0.038, with two unstable at light; Vt→M2 `design_lead_lag` at heavy "
           "0.155 → 0.039; Vm→δ2 at light 0.150 → unstable; δ→M2 robust (0.52–0.93 even with 20 ms).")
    L, H = st.lin["light"], st.lin["heavy"]
    vl, vh = _old("light", "Vt→M2 optimised"), _old("heavy", "Vt→M2 optimised")
    assert _close("0.301", _zmin_continuous(L, vl)[0]) and _close("0.087", _zmin(L, vl, 0.0)[0])
    assert _close("0.294", _zmin_continuous(H, vh)[0]) and _close("0.096", _zmin(H, vh, 0.0)[0])
    assert _close("0.042", _zmin(L, vl, 0.01)[0]) and _close("0.038", _zmin(H, vh, 0.01)[0])
    assert _zmin(L, vl, 0.02)[0] < 0 and not sampled_loop(L, vl, Td=0.02).stable
    d = _old("heavy", "Vt→M2 `design_lead_lag`")
    assert _close("0.155", _zmin_continuous(H, d)[0]) and _close("0.039", _zmin(H, d, 0.0)[0])
    v = _old("light", "Vm→δ2 `design_lead_lag`")
    assert _close("0.150", _zmin_continuous(L, v)[0]) and not sampled_loop(L, v).stable
    z = [_zmin(st.lin[p], _old(p, "δ→M2 optimised"), Td)[0] for p in st.op for Td in (0.0, 0.01, 0.02)]
    assert _close("0.52", min(z)) and _close("0.93", max(z))


def _instant_feedthrough_zmin(lin, c) -> float:
    """ζ_min of the sampled loop with the feed-through applied in the same sample (y_k = c x_k + d u_k):
    the loop without the sample of lateness (an algebraic loop solved in discrete time)."""
    from owpp_model.controllers.lead_lag.controller import pair_matrices
    from owpp_model.controllers.sampled_loop import zoh

    A, b, cc, d = pair_matrices(lin, c.input, c.output)
    Phi, Gam = zoh(A, b, c.Ts)
    Ad, Bd, Cd, Dd = c.discrete_ss()
    g = 1.0 / (1.0 - Dd * d)
    n, m = A.shape[0], Ad.shape[0]
    ru = np.concatenate([g * Dd * cc[0], g * Cd])                 # u_k over [x_k, z_k]
    ry = np.concatenate([cc[0], np.zeros(m)]) + d * ru            # y_k
    M = np.zeros((n + m, n + m))
    M[:n, :n] = Phi
    M[:n] += Gam @ ru[None, :]
    M[n:, n:] = Ad
    M[n:] += Bd[:, None] * ry[None, :]
    mu = np.linalg.eigvals(M).astype(complex)
    lam = (np.log(np.abs(mu)) + 1j * np.angle(mu)) / c.Ts
    return float(np.min(-lam.real / np.abs(lam)))


def test_why_the_algebraic_outputs_lose(st):
    _prose("Vm→δ2 design at light has Dd·d = −1.04 (a two-lead controller with Tustin direct gain 9.0, "
           "d = −0.116): that mode sits at μ = −1.12, outside the unit circle at the Nyquist frequency "
           "(λ = 10.97 + j314.16 1/s, a 50 Hz alternation), while its EM mode keeps ζ = 0.150.")
    L = st.lin["light"]
    v = _old("light", "Vm→δ2 `design_lead_lag`")
    Dd, d = v.discrete_ss()[3], _feedthrough(L, v)
    assert _stage_word(v) == "2 leads" and _close("9.0", Dd) and _close("-0.116", d)
    assert _close("-1.04", Dd * d)
    loop = sampled_loop(L, v)
    bad = loop.eigenvalues[np.argmax(loop.eigenvalues.real)]
    mu = np.exp(bad * v.Ts)
    assert _close("-1.12", mu.real) and abs(mu.imag) < 1e-6 and abs(mu) > 1
    assert _close("10.97", bad.real) and _close("314.16", abs(bad.imag))
    assert abs(bad.imag) == pytest.approx(math.pi / v.Ts) and _close("50", abs(bad.imag) / (2 * math.pi))
    assert _close("0.150", loop.zeta_em)
    assert sum(e.real > 0 for e in loop.eigenvalues) == 1                  # that mode alone
    _prose("its high-frequency loop gain Dc·d (the continuous controller's direct gain times d) is 0.72 at "
           "light and 0.79 at heavy, close to 1")
    _prose("it recovers 0.279 at light but only 0.095 at heavy, where the hold's half sample matters as much")
    _prose("0.148 / 0.152 at Ts = 5 ms, 0.234 / 0.230 at Ts = 1 ms (light / heavy), against 0.301 / 0.294 "
           "continuous")
    for p, dcd, inst, z5, z1, cont in (("light", "0.72", "0.279", "0.148", "0.234", "0.301"),
                                      ("heavy", "0.79", "0.095", "0.152", "0.230", "0.294")):
        c, lin = _old(p, "Vt→M2 optimised"), st.lin[p]
        assert _close(dcd, c.continuous_ss()[3][0, 0] * _feedthrough(lin, c))
        assert _close(inst, _instant_feedthrough_zmin(lin, c))
        for Ts, v in ((0.005, z5), (0.001, z1)):
            fine = om.LeadLagController(c.input, c.output, c.K, c.Tw, *c.stage_list[0],
                                        stages=c.stage_list, Ts=Ts)
            assert _close(v, _zmin(lin, fine, 0.0)[0])
        assert _close(cont, _zmin_continuous(lin, c)[0])
    _prose("the PSS's Pe does not respond algebraically to Upss (the exciter is in between)")
    for lin in st.lin.values():
        assert lin.D[lin.output_index("Pe"), lin.input_index("Upss")] == 0.0
        for o in ("delta", "omega"):
            assert np.all(lin.D[lin.output_index(o)] == 0.0)


def test_small_step_prose(st):
    _prose("ΔPm = 1e-4 pu at 0 s with the real limits (no limit acts: the command is never clipped), 20 s")
    assert (SMALL.events[0].value, SMALL.events[0].t, SMALL.t_end) == (1e-4, 0.0, 20.0)
    _prose("The rows are loops whose EM mode has no other mode within 0.1 1/s (today's Vt→M2 optimised "
           "designs have one within 0.03, and one fitted mode cannot stand for two)")
    _prose("The run decays as the sampled loop says (to 0.02 1/s), not as the continuous one: the issue's "
           "Vt→M2 controller decays at −0.312 1/s, against −1.070 1/s continuous.")
    from owpp_model.controllers.lead_lag.controller import continuous_loop

    for _, point, key in DECAY:
        c, r = _decay_run(st, point, key)
        assert r.status == "ok" and np.all(r.u_cmd == r.u)          # nothing clipped
        loop = sampled_loop(st.lin[point], c)
        ev = loop.eigenvalues[loop.eigenvalues.imag >= 0]
        assert np.sort(np.abs(ev - loop.em))[1] >= 0.1
        run = _identified_em(r, loop.em)
        assert abs(run.real - loop.em.real) <= 0.02
        if key[0] == "old":
            assert abs(run.real - continuous_loop(st.lin[point], c)[0].real) > 0.3
    c, r = _decay_run(st, "light", DECAY[0][2])
    assert _close("-0.312", _identified_em(r, sampled_loop(st.lin["light"], c).em).real)
    assert _close("-1.070", continuous_loop(st.lin["light"], c)[0].real)
    for p in st.op:                      # today's Vt→M2 optimised: a second mode within 0.03
        loop = sampled_loop(st.lin[p], st.design(p, "optimised", "M2", "Vt"))
        ev = loop.eigenvalues[loop.eigenvalues.imag >= 0]
        assert np.sort(np.abs(ev - loop.em))[1] < 0.03


# ---------------------------------------------------------------- section 4: margins

def _margins(st):
    from owpp_model.controllers.margins import loop_margins

    return {(p, n): (st.design(p, *key), loop_margins(st.lin[p], st.design(p, *key)))
            for p in st.op for n, key in LOOPS}


def test_margins_prose(st):
    from owpp_model.controllers.margins import GAIN_SCAN, MARGIN_FLOOR

    _prose("the gain scanned ×0.001…×100, then bisected")
    assert (GAIN_SCAN[0], GAIN_SCAN[-1]) == (pytest.approx(1e-3), pytest.approx(100.0))
    _prose("gain margin ≥ 6 dB up and ≤ −6 dB down, |phase margin| ≥ 30°, delay margin ≥ 50 ms")
    assert MARGIN_FLOOR == {"gain_db": 6.0, "phase_deg": 30.0, "delay_s": 0.05}
    m = _margins(st)
    for (p, n), (c, g) in m.items():      # the gain margins, checked on python-control's loop
        if not g.stable:
            continue
        for db, sign in ((g.gm_up_db, 1), (g.gm_down_db, -1)):
            if math.isfinite(db):
                k = 10 ** (db / 20)
                inside, outside = k / 1.02 ** sign, k * 1.02 ** sign
                assert _zmin(st.lin[p], dataclasses.replace(c, K=c.K * inside))[0] > 0, (p, n, db)
                assert _zmin(st.lin[p], dataclasses.replace(c, K=c.K * outside))[0] < 0, (p, n, db)
    _prose("Most designs of this table have a negative one.")
    assert sum(g.pm_deg < 0 for _, g in m.values()) > len(m) / 2
    for p in st.op:
        assert em_residue(st.lin[p], "M2", "delta")[0].real > 0
    _prose("The δ, Δω, Pe and Vm designs and the PSS meet every floor, with delay margins of 125–513 ms, "
           "except Pe→δ2 at light, whose phase margin −29.7° is just inside ±30° (its gain margins "
           "+16.2 / −6.5 dB and delay margin 407 ms meet their floors).")
    good = {k: g for k, (c, g) in m.items() if not k[1].startswith("Vt")}
    assert all(not g.missed for k, g in good.items() if k != ("light", "Pe→δ2"))
    dms = [g.dm_s for g in good.values()]
    assert _close("125", 1e3 * min(dms)) and _close("513", 1e3 * max(dms))
    g = good["light", "Pe→δ2"]
    assert len(g.missed) == 1 and g.missed[0].startswith("phase margin")
    assert _close("-29.7", g.pm_deg) and abs(g.pm_deg) < 30
    assert _close("16.2", g.gm_up_db) and _close("-6.5", g.gm_down_db) and _close("407", 1e3 * g.dm_s)
    _prose("The Vt→M2 designs miss all four: gain margins of +0.6…+0.8 dB up and −1.4…−2.9 dB down, "
           "phase margins of 3–10°, delay margins of 16–49 ms.")
    vt = [m[p, n][1] for p in st.op for n in ("Vt→M2 optimised", "Vt→M2 `design_lead_lag`")]
    assert all(len(g.missed) == 4 for g in vt)
    for vals, lo, hi in (([g.gm_up_db for g in vt], "0.6", "0.8"),
                         ([g.gm_down_db for g in vt], "-2.9", "-1.4"),
                         ([g.pm_deg for g in vt], "3", "10"), ([1e3 * g.dm_s for g in vt], "16", "49")):
        assert _close(lo, min(vals)) and _close(hi, max(vals))
    _prose("the robustness stage ran and was kept for both, but within the gain bound no Vt→M2 lead-lag "
           "found by the optimiser survives ×0.5/×2 and 50 ms more")
    from owpp_model.controllers.lead_lag.tuning import ROBUST_DELAY_S, ROBUST_GAINS, ROBUST_WEIGHT

    assert (ROBUST_GAINS, ROBUST_DELAY_S, ROBUST_WEIGHT) == ((0.5, 2.0), 0.05, 0.2)
    _prose("and 50 ms more delay —, 0.2 per unit of its negative ζ_min")
    _prose("(section 3: ×0.9 and ×1.1 already lose it)")
    for p in st.op:
        c = st.design(p, "optimised", "M2", "Vt")
        z = c.design["zeta_min"]
        assert _zmin(st.lin[p], dataclasses.replace(c, K=0.9 * c.K))[0] < z / 4
        assert _zmin(st.lin[p], dataclasses.replace(c, K=1.1 * c.K))[0] < 0
    for p in st.op:
        c = st.design(p, "optimised", "M2", "Vt")
        assert c.design["robust_stage"] is True
        assert _zmin(st.lin[p], dataclasses.replace(c, K=0.5 * c.K))[0] < 0
        assert _zmin(st.lin[p], dataclasses.replace(c, K=2 * c.K))[0] < 0
        assert _zmin(st.lin[p], c, c.Td + 0.05)[0] < 0
    _prose("The Vt→M2 residue design is unstable in the loop that runs: it has no margins.")
    for p in st.op:
        c, g = m[p, "Vt→M2 residue"]
        assert not g.stable and not c.design["stable"]


def test_the_issue_check(st):
    _prose("gives a continuous ζ_min of **0.257 at light**")
    _prose("and **0.137 at heavy**")
    _prose("this model's `om.HEAVY` gives 0.137 with two independent computations")
    ll = om.LeadLagController("M2", "Vt", 20.0, 10.0, 0.1, 0.316)
    assert ll.T1 < ll.T2                                                          # lag stages
    assert _close("0.257", _zmin_continuous(st.lin["light"], ll)[0])
    assert _close("0.137", _zmin_continuous(st.lin["heavy"], ll)[0])
    _prose("In the loop that runs it has ζ_min 0.197 / 0.135 (light / heavy) without delay, "
           "0.046 / 0.050 with 10 ms and 0.005 / 0.049 with Vt's default 20 ms.")
    from owpp_model.controllers.sampled_loop import default_delay
    assert default_delay("M2", "Vt") == 0.02
    for point, vals in (("light", ("0.197", "0.046", "0.005")), ("heavy", ("0.135", "0.050", "0.049"))):
        for Td, v in zip((0.0, 0.01, 0.02), vals, strict=True):
            z = _zmin(st.lin[point], ll, Td)[0]
            assert _close(v, z) and z == pytest.approx(sampled_loop(st.lin[point], ll, Td=Td).zeta_min,
                                                       abs=1e-6)


def test_vt_m2_optimised(st):
    _prose("ζ_min 0.189 at light (K = 16.2, stages (0.026, 0.255), (0.181, 0.356) s: lags) and "
           "0.212 at heavy (K = 26.5, three stages), robust over both points 0.152 (K = 22.1); their "
           "continuous ζ_min is 0.157 / 0.179. The residue design reaches −0.097 / −0.068.")
    lc, hc = st.design("light", "optimised", "M2", "Vt"), st.design("heavy", "optimised", "M2", "Vt")
    assert lc.Td == hc.Td == 0.02
    assert _close("0.189", _zmin(st.lin["light"], lc)[0]) and _close("16.2", lc.K)
    for (t1, t2), (d1, d2) in zip(lc.stage_list, (("0.026", "0.255"), ("0.181", "0.356")), strict=True):
        assert _close(d1, t1) and _close(d2, t2) and t1 < t2
    assert _close("0.212", _zmin(st.lin["heavy"], hc)[0]) and _close("26.5", hc.K)
    assert len(hc.stage_list) == 3
    assert _close("0.157", _zmin_continuous(st.lin["light"], lc)[0])
    assert _close("0.179", _zmin_continuous(st.lin["heavy"], hc)[0])
    rob = tune_lead_lag([st.lin["light"], st.lin["heavy"]], "M2", "Vt")
    assert _close("0.152", rob.design["zeta_min"]) and _close("22.1", rob.K)
    assert _close("0.152", min(_zmin(st.lin[p], rob)[0] for p in ("light", "heavy")))
    assert _close("-0.097", st.design("light", "residue", "M2", "Vt").design["zeta_min"])
    assert _close("-0.068", st.design("heavy", "residue", "M2", "Vt").design["zeta_min"])
    assert "0.3 s aim" not in _text() and "benchmarks/bench_simulate.py" in _text()
    _prose("the same controller with its gain ×0.9 has ζ_min 0.025 / 0.036 and with ×1.1 it is "
           "unstable (−0.004 / −0.036); ×0.5 leaves it unstable (−0.080 / −0.059).")
    for c, lin, vals in ((lc, st.lin["light"], ("0.025", "-0.004", "-0.080")),
                         (hc, st.lin["heavy"], ("0.036", "-0.036", "-0.059"))):
        for g, v in zip((0.9, 1.1, 0.5), vals, strict=True):
            assert _close(v, _zmin(lin, dataclasses.replace(c, K=g * c.K))[0])


def _bounds_recomputed(c) -> str:
    """The bound tags of a design from its parameters (independent of ``at_bounds``)."""
    from owpp_model.controllers.lead_lag.tuning import T_MAX, T_MIN, W_GRID

    tags = []
    st_ = c.stage_list
    if any(max(a / b, b / a) >= ALPHA_MAX * (1 - 1e-3) for a, b in st_):
        tags.append("ratio")
    if any(t <= T_MIN * (1 + 1e-6) or t >= T_MAX * (1 - 1e-6) for ab in st_ for t in ab):
        tags.append("T")
    if max(abs(c.transfer(1j * w)) for w in W_GRID) >= 0.98 * c.design["gain_max"]:
        tags.append("gain")
    return tags


def test_bounds_prose(st):
    _prose("a stage ratio at 20, a time constant at 0.01 s or 5 s, the peak gain within 2 % of `gain_max`")
    from owpp_model.controllers.lead_lag.tuning import T_MAX, T_MIN
    assert (ALPHA_MAX, T_MIN, T_MAX) == (20.0, 0.01, 5.0)
    _prose("30 of the 72 optimised designs have at least one, most often the peak gain (18), then a "
           "stage ratio (9) and a time constant (7).")
    n = hit = 0
    count = {"ratio": 0, "T": 0, "gain": 0}
    for p in st.op:
        for inp, out in st.acting_pairs:
            if inp not in PAIR_INPUTS:
                continue
            c = st.design(p, "optimised", inp, out)
            tags = _bounds_recomputed(c)
            lib = _bound_tags(c.design["at_bounds"])
            assert set(tags) == (set() if lib == "–" else set(lib.split(", "))), (p, inp, out, lib)
            n += 1
            hit += bool(tags)
            for t in tags:
                count[t] += 1
    assert (n, hit, count["gain"], count["ratio"], count["T"]) == (72, 30, 18, 9, 7)
    _prose("δ→M2 optimised at heavy has its peak gain at the bound, at light none; Vt→M2 optimised at "
           "heavy has its peak gain at 24.7 of 25, at light none.")
    assert _bounds_recomputed(st.design("heavy", "optimised", "M2", "delta")) == ["gain"]
    assert _bounds_recomputed(st.design("light", "optimised", "M2", "delta")) == []
    hv = st.design("heavy", "optimised", "M2", "Vt")
    assert _bounds_recomputed(hv) == ["gain"] and hv.design["at_bounds"] == ["peak gain 24.7 of the bound 25"]
    assert _bounds_recomputed(st.design("light", "optimised", "M2", "Vt")) == []


def _doc_blas() -> tuple[list[str], list[list[str]]]:
    return _doc_table("blas")


def test_blas_table_current_kernel(st):
    """The column of the kernels this process runs with is recomputed; the spread of each row is
    its cells' range. The other kernels' columns need other processes (next test)."""
    from blas_kernels import numpy_core

    cols, rows = _doc_blas()
    assert cols[:2] == ["point", "output → input"] and cols[-1] == "spread"
    kernels = [c.split(" ")[0] for c in cols[2:-1]]
    assert kernels == list(BLAS_CORES)
    for r in rows:
        vals = [float(x) for x in r[2:-1]]                      # printed to 0.001: ± one digit
        assert abs(float(r[-1]) - (max(vals) - min(vals))) <= 0.0011, r
        assert float(r[-1]) >= 0.01 - 1e-9
    core = numpy_core()
    if core not in kernels:
        pytest.skip(f"this process runs OpenBLAS {core}, not one of the table's kernels")
    k = kernels.index(core)
    for r in rows:
        point, (out, inp) = r[0], r[1].split(" → ")
        z = st.design(point, "optimised", inp, out).design["zeta_min"]
        assert _close(r[2 + k], z), (r, z)


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("OWPP_BLAS_SPREAD") != "1",
                    reason="runs the optimiser on five OpenBLAS kernels, one process each (minutes): "
                           "set OWPP_BLAS_SPREAD=1")
def test_blas_spread_across_kernels():
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import blas_spread

    res = blas_spread.measure()
    assert [res[c]["core"] for c in blas_spread.CORES] == list(BLAS_CORES)
    rows = blas_spread.spread_rows(res)
    shown = [r for r in rows if r[3] >= blas_spread.SPREAD_SHOWN]
    _, drows = _doc_blas()
    assert len(drows) == len(shown)
    for d, (point, pair, z, sp) in zip(drows, shown, strict=True):
        assert d[:2] == [point, pair] and all(_close(a, b) for a, b in zip(d[2:], [*z, sp], strict=True))
    _prose("of the 72 optimised designs of the table below, 44 give the same ζ_min to 0.001 on the five "
           "kernels, 16 differ by 0.01 or more, the largest by 0.153 (δ→Upss at heavy)")
    sp = [r[3] for r in rows]
    assert (len(sp), sum(s <= 1e-3 for s in sp), len(shown)) == (72, 44, 16)
    assert rows[0][:2] == ("heavy", "delta → Upss") and _close("0.153", rows[0][3])
    _prose("in the sampled loop those two differ by 0.005 and 0.114 over the five kernels")
    spread = {(r[0], r[1]): r[3] for r in rows}
    assert _close("0.005", spread["heavy", "Pe → M2"]) and _close("0.114", spread["heavy", "Pe → delta2"])


def test_the_issue_s_kernel_figures_were_the_continuous_loop_s(st):
    _prose("The issue's heavy Pe→M2 (0.512 / 0.457) and Pe→δ2 (0.552 / 0.517) were the continuous loop's")
    for name, v in (("Pe→M2 optimised", "0.457"), ("Pe→δ2 optimised", "0.517")):
        assert _close(v, _zmin_continuous(st.lin["heavy"], _old("heavy", name))[0])
    _prose("The residue designs do not depend on the kernels (`tests/test_kernels.py`).")


def test_pair_table_prose(st):
    assert {i for i in om.CONTROL_INPUTS} - {i for i, _ in st.acting_pairs} == {"M1", "delta1", "Qw"}
    _prose("at light Vt→Pw, Vt→Upss (the AVR loop itself), Qhvdc→M2 and Qhvdc→Pw, at heavy "
           "Vt→Pw, Vt→Upss and Qhvdc→M2")
    neg = {p: {(o, i) for i, o in st.acting_pairs if i in PAIR_INPUTS
               and st.design(p, "optimised", i, o).design["zeta_min"] < 0} for p in st.op}
    assert neg["light"] == {("Vt", "Pw"), ("Vt", "Upss"), ("Qhvdc", "M2"), ("Qhvdc", "Pw")}
    assert neg["heavy"] == {("Vt", "Pw"), ("Vt", "Upss"), ("Qhvdc", "M2")}
    _prose("ζ = 1.000 means every mode of the loop is real")
    n = 0
    for p in st.op:
        for i, o in st.acting_pairs:
            c = st.design(p, "optimised", i, o) if i in PAIR_INPUTS else None
            if c is not None and c.design["zeta_min"] >= 0.9995:
                ev = _zmin(st.lin[p], c)[1]
                assert np.all(np.abs(ev.imag) <= 1e-9 * np.abs(ev)), (p, i, o)
                n += 1
    assert n >= 1


# ---------------------------------------------------------------- sections 6-7: metrics and runs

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
    _prose("(heavy ITAE 0.077 vs 0.124 for the δ→M2 lead-lag, which spends 21 % of the run at a "
           "limit, mostly M2's upper one)")
    assert _close("0.077", m["heavy", 1]["itae_omega"]) and _close("0.124", m["heavy", 3]["itae_omega"])
    assert round(m["heavy", 3]["time_at_limit_pct"]) == 21
    assert _upper_share(st.run("heavy", RUNS[3][1])) > 0.5
    _prose("matches the PSS at heavy (0.078) and beats it at light (0.053)")
    assert _close("0.078", m["heavy", 4]["itae_omega"]) and _close("0.053", m["light", 4]["itae_omega"])
    assert m["light", 4]["itae_omega"] < m["light", 1]["itae_omega"]
    _prose("that costs actuator range in the nonlinear run (section 7)")
    for p in st.op:                                   # overdamping with more gain, more time at limit
        assert m[p, 4]["time_at_limit_pct"] > m[p, 3]["time_at_limit_pct"]
        assert m[p, 4]["zeta_em_cl"] > 0.5 and abs(st.design(p, "optimised", "M2", "delta").K) > abs(
            st.design(p, "residue", "M2", "delta").K)
    _prose("at the price of 16–29 % of the run at the limit")
    assert [round(m[p, 4]["time_at_limit_pct"]) for p in ("light", "heavy")] == [16, 29]
    _prose("the optimised one (ζ 0.19–0.21 in the loop that runs) has its command clipped for 40–51 % of "
           "the run, about half of that time at M2's 0.02–0.03 of upward room, and its response damping "
           "is 0.01.")
    assert [round(m[p, 6]["zeta_em_cl"], 2) for p in ("light", "heavy")] == [0.19, 0.21]
    assert [round(m[p, 6]["time_at_limit_pct"]) for p in ("light", "heavy")] == [40, 51]
    assert all(0.4 < _upper_share(st.run(p, RUNS[6][1])) < 0.6 for p in st.op)
    assert [round(m[p, 6]["zeta_est"], 2) for p in ("light", "heavy")] == [0.01, 0.01]
    _prose("but its gain margins are under 3 dB (section 4)")
    _prose("and at half the gain the loop is unstable")
    from owpp_model.controllers.margins import loop_margins

    for p in st.op:
        c = st.design(p, "optimised", "M2", "Vt")
        g = loop_margins(st.lin[p], c)
        assert g.gm_up_db < 3 and g.gm_down_db > -3
        assert _zmin(st.lin[p], dataclasses.replace(c, K=0.5 * c.K))[0] < 0
    _prose("The design ζ of the issue's Vt→M2 controllers (0.29–0.30) was, in addition, the continuous "
           "loop's")
    assert [round(_zmin_continuous(st.lin[p], _old(p, "Vt→M2 optimised"))[0], 2)
            for p in ("heavy", "light")] == [0.29, 0.30]


# ---------------------------------------------------------------- section 8: best pair

def test_best_pair_prose(st, monkeypatch):
    from owpp_model.controllers.lead_lag.tuning import _Problem

    _prose("the best ζ_min of 24 closed-loop evaluations")
    calls = []
    monkeypatch.setattr(_Problem, "cost_gains", lambda self, stages, gains, f=_Problem.cost_gains:
                        calls.append(len(gains)) or f(self, stages, gains))
    from owpp_model.controllers.lead_lag.tuning import screen_lead_lag
    screen_lead_lag(st.lin["heavy"], "M2", "delta")
    assert sum(calls) == 24
    monkeypatch.undo()
    _prose("(not here: with `n_simulate=3` the heavy pick is also Δω→δ2, cost 0.080)")
    for r in (st.best3, st.best):
        assert (r.pick.output, r.pick.input) == ("omega", "delta2") and _close("0.080", r.pick.cost)
    assert st.best3.pick.cost >= st.best.pick.cost                 # fewer simulated never find better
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
               1e-4, 0.005, 0.004, 0.001, 0.316, 0.170, 0.15,
               21, 7, 8, 614, 512, 180, 2005, 2.4, 0.512, 0.552}
"""Numbers of the prose that are not model results: issue 11 items 1-4 and 6, 'Table 1', section
numbers, Kundur §12.5 and IEEE 421.5, the controller limits ±0.1 and the PSS's −0.05/+0.1, Tw = 10 s,
NEAR_ZERO = 0.5, the time-constant clip [0.01, 5] s, the 0.05–200 rad/s grid, the Y_REF values
(0.01, 1e-4 = 0.005 Hz, 0.004), the screen's 1–3 stages, ratios 0.1…10 at 0.5/1/2·|λ| and 0.9·gain_max,
400 Nelder-Mead evaluations, the cap's 0.005 and 0.001, the issue's K = 20, T1 = 0.1, T2 = 0.316 and
its quoted 0.170, the target 0.15, the neighbours P ± 0.05 / Pw ± 0.1, the cost formula's 1 and 0,
and the run times marked as measured on a 2-core machine (1–2 s); issue 21, sections 7 and 8, commit
614ec4c, AVX-512, the 180° of the phase margin's definition, Skogestad & Postlethwaite 2005 §2.4, and
the issue's 0.512 and 0.552 (614ec4c's continuous-loop designs on Haswell kernels: that code, not
this file's, recomputes them; their SkylakeX 0.457 and 0.517 are checked here, from :data:`OLD`).
Each is checked in :func:`test_stated_choices_are_the_code_s` where it is a setting of the code."""


def test_every_number_of_the_doc_is_checked():
    """Outside the tables, every number of sections 1–8 is inside a sentence this file checks, or
    a definition (section 9, the neural controller at rest, is checked number by number by
    tests/test_neural_rest.py)."""
    import ast

    src = Path(__file__).read_text()
    checked = [n.value for n in ast.walk(ast.parse(src))
               if isinstance(n, ast.Constant) and isinstance(n.value, str) and len(n.value) > 12]
    body = _text().split("\n## 9. ", 1)[0]
    text = " ".join(ln for ln in body.splitlines() if not ln.startswith("|"))
    text = " ".join(text.split())
    for frag in sorted(checked, key=len, reverse=True):
        text = text.replace(frag, " ")
    left = [v for v in _nums(text) if abs(v) not in DEFINITIONS]
    assert not left, f"numbers of docs/control.md that no test computes: {left}"


if __name__ == "__main__":
    # the tables as the doc shows them (the blas table: benchmarks/blas_spread.py); run with
    # OPENBLAS_CORETYPE=SkylakeX for the documented kernels (the pytest session asks for them itself)
    s = Study()
    for key, fn in (("antiwindup", table_antiwindup),
                    ("loop-light", lambda s: table_loop(s, "light")),
                    ("loop-heavy", lambda s: table_loop(s, "heavy")),
                    ("reviewer", table_reviewer), ("decay", table_decay), ("pairs", table_pairs),
                    ("margins", table_margins),
                    ("heavy", lambda s: table_runs(s, "heavy")), ("light", lambda s: table_runs(s, "light")),
                    ("bestpair", table_best)):
        cols, rows = fn(s)
        print(f"<!-- control:{key} -->\n")
        print("| " + " | ".join(c.replace("|", "\\|") for c in cols) + " |")
        print("|" + "---|" * len(cols))
        for r in rows:
            print("| " + " | ".join(c.replace("|", "\\|") for c in r) + " |")
        print()
