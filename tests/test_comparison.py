"""Claim 3 redone (issue 11 item 5): the study recomputed, compared with docs/reproduction.md.

The whole study runs once per session (about half a minute): every table of
the doc is compared cell by cell with the model, every number of the claim-3
prose must be a computed one (or a stated definition), and each verdict
sentence has its own assertion on the computed runs.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model.model.actuators import headroom
from owpp_model.paper import claim3 as C

DOC = Path(__file__).resolve().parents[1] / "docs" / "reproduction.md"
NUM = re.compile(r"(?<![\w.])[-−]?\d+(?:\.\d+)?(?:e-?\d+)?")


@pytest.fixture(scope="module")
def study():
    return C.run_study()


@pytest.fixture(scope="module")
def tabs(study):
    return C.tables(study)


def _claim3_text() -> str:
    text = DOC.read_text()
    return text[text.index("## Claim 3"):]


def _doc_table(key: str) -> tuple[list[str], list[list[str]]]:
    """(columns, rows) of the markdown table after ``<!-- claim3:key -->`` in the doc."""
    return marked_table(_claim3_text(), f"<!-- claim3:{key} -->")


def _nums(s: str) -> list[float]:
    return [float(x.replace("−", "-")) for x in NUM.findall(s)]


def _same_cell(doc: str, model: str) -> bool:
    a, b = _nums(doc), _nums(model)
    if re.sub(NUM, "#", doc) != re.sub(NUM, "#", model) or len(a) != len(b):
        return False
    # the doc's digits: equal to rounding (0.6 of the last printed digit, 0.5 % relative slack)
    return all(abs(x - y) <= max(0.005 * abs(y), 1e-12) + 0.6 * 10 ** -_decimals(t)
               for x, y, t in zip(a, b, NUM.findall(doc), strict=True))


def _decimals(tok: str) -> int:
    if "e" in tok:
        mant, ex = tok.split("e")
        return (len(mant.split(".")[1]) if "." in mant else 0) - int(ex)
    return len(tok.split(".")[1]) if "." in tok else 0


@pytest.mark.parametrize("key", ["headroom", "a", "b", "c", "d", "e", "f"])
def test_doc_tables_equal_the_model(tabs, key):
    cols, rows = tabs[key]
    dcols, drows = _doc_table(key)
    assert tuple(dcols) == cols
    assert len(drows) == len(rows), f"table {key}: {len(drows)} rows in the doc, {len(rows)} computed"
    for dr, mr in zip(drows, rows, strict=True):
        bad = [(d, m) for d, m in zip(dr, mr, strict=True) if not _same_cell(d, m)]
        assert not bad, f"table {key}, row {mr[:2]}: doc vs model {bad}"


DEFINITIONS = {0.05, 7, 10, 20, 0.1, 0.15, 0.2, 0.3, 2, 3, 1, 4, 0.01, 5}
"""Numbers of the claim-3 prose that are inputs, not results: the scenarios (ΔPm 0.05 pu at
0 s, 7 cycles at 10 s, 20 s; ΔM2 0.01 at 0 s, ΔPw 0.1 at 5 s), the controller limits (0.1,
−0.05 … is 0.05), the ζ targets, the 10 ms sample and 20 ms delay, 'claim 3', 'Table 1',
a ratio of 1, the 2 % band, the doc's section numbers and the pre-training version 4."""


def test_every_number_of_the_prose_is_computed(tabs):
    text = _claim3_text()
    prose = text[:text.index("<!-- claim3:")]
    computed = {round(v, 12) for _, rows in tabs.values() for r in rows for c in r for v in _nums(c)}
    computed |= {round(om.SystemParams().M_max, 4)}   # tested below
    missing = [v for v in _nums(prose) if round(v, 12) not in computed and v not in DEFINITIONS
               and -v not in DEFINITIONS]
    assert not missing, f"numbers of the claim-3 prose that the study does not compute: {missing}"


def _run(runs, point, kind, output="delta", designed_at=None):
    out = "–" if kind in C.PAIR_FREE else output
    hits = [r for r in runs if r.point == point and r.kind == kind and r.output == out
            and (designed_at is None or r.designed_at == designed_at)]
    assert len(hits) == 1, (point, kind, output, designed_at)
    return hits[0]


def test_run_count_and_headroom(study):
    n_rows = 2 + 2 * 5                          # none, PSS; five M2 kinds on each of two pairs
    assert len(study.main) == len(study.no_limits) == len(study.linear) == 2 * n_rows
    for name in ("light", "heavy"):
        m2, _, up = study.headroom[name]
        assert up < 0.3 * 0.1 and m2 + up == pytest.approx(om.SystemParams().M_max)


def _ok(runs, pt):
    return {(r.kind, r.output): r.itae for r in runs if r.point == pt and r.status == "ok"}


def test_verdict_the_paper_s_linear_test(study):
    lin = study.linear
    h = _ok(lin, "heavy")
    nn = h["neural online", "delta"]
    assert nn < h["lead-lag residue", "delta"] and nn < h["PSS", "–"]
    assert h["lead-lag optimised", "delta"] < nn and h["lead-lag robust", "delta"] < nn
    lt = _ok(lin, "light")
    nn = lt["neural online", "delta"]
    assert nn > lt["PSS", "–"]
    assert all(nn > v for (k, y), v in lt.items() if k.startswith("lead-lag") and y == "delta")
    for pt in ("light", "heavy"):
        for k in ("neural online", "neural frozen"):
            assert _run(lin, pt, k, "Vt").status == "unstable"
        for k in ("lead-lag residue", "lead-lag robust"):
            assert _run(lin, pt, k, "Vt").status == "ok"
        assert _run(lin, pt, "none").status == "unstable"
    # the optimised Vt → M2 lead-lag grows at heavy once it saturates: it has almost no
    # gain-reduction margin although its sampled ζ_min is positive
    grows = _run(lin, "heavy", "lead-lag optimised", "Vt")
    assert grows.status == "unstable" and grows.limit_pct != grows.limit_pct   # NaN: not ok
    assert grows.zeta_cl == pytest.approx(0.212, abs=5e-4)
    c = C.design("lead-lag optimised", "Vt", C.Point.at(1.0))
    assert -3.0 < c.design["margins"].gm_down_db < 0.0
    assert _run(lin, "light", "lead-lag optimised", "Vt").status == "ok"


def test_verdict_the_paper_s_nonlinear_scenario(study):
    heavy = sorted(_ok(study.main, "heavy").items(), key=lambda kv: kv[1])
    assert {k for k, _ in heavy[:3]} == {("PSS", "–"), ("lead-lag optimised", "delta"),
                                         ("lead-lag robust", "delta")}
    assert heavy[3][0] == ("neural online", "delta")
    assert heavy[3][1] < _ok(study.main, "heavy")["lead-lag residue", "delta"]
    light = sorted(_ok(study.main, "light").items(), key=lambda kv: kv[1])
    assert light[0][0] == ("lead-lag robust", "delta")
    nn = _run(study.main, "light", "neural online")
    assert nn.status == "ok" and 5.5 < nn.itae / light[0][1] < 7      # "six times"
    assert _run(study.main, "light", "neural frozen").status == "pole_slip"
    for pt in ("light", "heavy"):
        assert _run(study.main, pt, "none").status == "pole_slip"
        for k in C.KINDS[2:]:
            status = _run(study.main, pt, k, "Vt").status
            assert (status == "ok") == k.startswith("lead-lag"), (pt, k)


def test_verdict_the_robust_fixed_design_beats_the_neural_controller_everywhere(study):
    runs = study.main + study.off_design
    points = ("light", "0.25", "0.5", "0.75", "heavy")
    def robust(pt):
        return _run(study.main if pt in ("light", "heavy") else study.off_design, pt,
                    "lead-lag robust", "delta", C.RANGE)

    for pt in points:
        rob = robust(pt)
        assert rob.status == "ok"
        for r in runs:
            if r.point == pt and r.kind.startswith("neural") and r.output == "delta" and r.status == "ok":
                assert rob.itae < r.itae, (pt, r.kind, r.designed_at)
    for pt in ("light", "heavy"):
        rob = _run(study.linear, pt, "lead-lag robust")
        assert all(rob.itae < r.itae for r in study.linear if r.point == pt and r.status == "ok"
                   and r.kind.startswith("neural"))
    nn = [_run(study.off_design, pt, "neural online", "delta", "heavy").itae for pt in points[:-1]]
    rb = [robust(pt).itae for pt in points]
    assert min(rb) == pytest.approx(0.0464, abs=5e-5) and max(rb) == pytest.approx(0.08, abs=5e-4)
    nn.append(_run(study.main, "heavy", "neural online").itae)
    assert min(nn) == pytest.approx(0.0518, abs=5e-5) and max(nn) == pytest.approx(0.0864, abs=5e-5)


def test_verdict_headroom_and_the_limit(study):
    ll = [r.limit_pct for r in study.main if r.kind.startswith("lead-lag")]
    assert min(ll) == pytest.approx(9.45, abs=0.005) and max(ll) == pytest.approx(51.4, abs=0.05)
    for pt in ("light", "heavy"):
        assert _run(study.main, pt, "PSS").limit_pct < min(
            r.limit_pct for r in study.main if r.point == pt and r.kind.startswith("lead-lag"))
    ratios = []
    for f in study.no_limits:
        w = _run(study.main, f.point, f.kind, f.output)
        if f.kind.startswith("lead-lag"):
            ratios.append(f.itae / w.itae)
        elif f.kind == "PSS":
            assert f.itae == w.itae          # Upss's range is the PSS's own limits
        if w.status != "ok":
            assert f.status == w.status      # pole slips stay pole slips
    assert min(ratios) == pytest.approx(0.363, abs=5e-4) and max(ratios) == pytest.approx(0.797, abs=5e-4)
    nl = {(r.point, r.kind, r.output): r for r in study.no_limits}
    assert nl["heavy", "lead-lag optimised", "delta"].itae < _run(study.main, "heavy", "PSS").itae


def test_verdict_zeta_target(study):
    for pt in ("light", "heavy"):
        d = [r.itae for r in study.zeta if r.point == pt and r.output == "delta"]
        assert d == sorted(d, reverse=True)          # a higher target, a lower ITAE on δ → M2
        vt = [r.zeta_cl for r in study.zeta if r.point == pt and r.output == "Vt"]
        cap = {"light": 0.185, "heavy": 0.15}[pt]    # what the sampled Vt → M2 loop can reach
        assert max(vt) == pytest.approx(cap, abs=0.005) and min(vt) >= 0.15 - 0.001


def test_verdict_adaptation(study):
    on = lambda pt, y: _run(study.main, pt, "neural online", y)   # noqa: E731
    fr = lambda pt, y: _run(study.main, pt, "neural frozen", y)   # noqa: E731
    assert on("heavy", "delta").itae < fr("heavy", "delta").itae
    assert on("light", "delta").status == "ok" and fr("light", "delta").status == "pole_slip"
    for r in study.main + study.off_design:
        if r.kind.startswith("neural") and r.output == "Vt":
            assert r.status == "pole_slip", r


def test_verdict_off_design(study):
    runs = study.main + study.off_design
    points = ("light", "0.25", "0.5", "0.75", "heavy")
    for r in runs:
        if r.kind.startswith("lead-lag"):
            assert r.status == "ok", r
    for pt in points:
        ok = [r for r in runs if r.point == pt and r.status == "ok"]
        best = min(ok, key=lambda r: r.itae)
        assert (best.kind, best.designed_at) == ("PSS", "heavy"), pt
    pss = _run(study.off_design, "heavy", "PSS", designed_at="light")
    assert pss.status == "pole_slip" and pss.zeta_cl < 0
    vt = _run(study.off_design, "light", "lead-lag residue", "Vt", "heavy")
    assert vt.zeta_cl < 0 and vt.status == "ok"


def test_actuator_limits_option_drops_only_the_headroom_clip():
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.HEAVY)
    lin = om.linearize(op)
    ll = om.design_lead_lag(lin, "M2", "delta")
    sc = om.scenarios.paper_nonlinear_heavy(t_end=12.0)
    down, up = headroom(op, "M2")
    real = om.simulate(op, sc, ll)
    free = om.simulate(op, sc, ll, actuator_limits=False)
    assert real.u.max() <= up + 1e-12 and np.isclose(real.u.max(), up)
    assert free.u.max() > 1.5 * up                      # the converter got more than M2's room
    assert free.u.max() <= ll.u_max and free.u.min() >= ll.u_min   # the controller's own limits stay
    m2 = op.u["M2"] + free.u
    assert m2.max() > p.M_max                           # the modulation index beyond M_max
    lres = om.simulate_linear(lin, om.scenarios.step_Pm(0.05), ll, actuator_limits=False)
    assert lres.u.max() > up and lres.u.max() <= ll.u_max


def test_bad_study_input_is_named():
    with pytest.raises(C.StudyInputError, match=r"\[0, 1\]"):
        C.conditions_at(1.5)
    assert C.conditions_at(0.0) is om.LIGHT and C.conditions_at(1.0) is om.HEAVY
    mid = C.conditions_at(0.5)
    assert mid.P == pytest.approx(0.25) and mid.Pw == pytest.approx(1.05) and mid.Qw == pytest.approx(0.25)
    pt = C.Point.at(0.0)
    with pytest.raises(C.StudyInputError, match="kind"):
        C.design("fuzzy", "delta", pt)
    with pytest.raises(C.StudyInputError, match="output"):
        C.design("PSS", "Pe", pt)


def test_frozen_neural_weights_do_not_move():
    pt = C.Point.at(1.0)
    nn = C.design("neural frozen", "delta", pt)
    before = {k: v.clone() for k, v in nn.controller.state_dict().items()}
    om.simulate(pt.op, om.Scenario((om.Step(0.0, "Pm", 0.05),), t_end=3.0), nn)
    after = nn.controller.state_dict()
    assert all(bool((before[k] == after[k]).all()) for k in before)
    online = C.design("neural online", "delta", pt)
    om.simulate(pt.op, om.Scenario((om.Step(0.0, "Pm", 0.05),), t_end=3.0), online)
    assert not all(bool((before[k] == online.controller.state_dict()[k]).all()) for k in before)
    assert math.isnan(C.run_one(nn, "neural frozen", "delta", pt, "heavy").zeta_cl)
