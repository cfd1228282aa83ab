"""docs/reproduction.md, claim 3 over the operating range: the atlas tables equal the model's,
and every statement of the text is checked on the maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model.atlas.verdict import POINTS, ZETA_TOL, atlas_verdict, verdict_tables
from owpp_model.params import I_EQ

DOC = Path(__file__).resolve().parents[1] / "docs" / "reproduction.md"


@pytest.fixture(scope="module")
def verdict():
    return atlas_verdict()


@pytest.fixture(scope="module")
def text() -> str:
    return DOC.read_text(encoding="utf-8")


@pytest.mark.parametrize("key", ["ss", "gain", "cct", "window"])
def test_the_doc_tables_are_the_models(verdict, text, key) -> None:
    cols, rows = marked_table(text, f"<!-- atlas:{key} -->")
    mcols, mrows = verdict_tables(verdict)[key]
    assert tuple(cols) == mcols
    assert [tuple(r) for r in rows] == mrows


def _z(m, name):
    return m.zeta_min[list(m.controllers).index(name)]


def _c(tm, name):
    return tm.cct_s[list(tm.controllers).index(name)][tm.feasible]


def test_the_small_signal_statements(verdict, text) -> None:
    prose = " ".join(text.split())
    assert "the EM mode is unstable in every cell but one" in prose
    for name, m in verdict.small_signal.items():
        f = m.feasible
        none = _z(m, "none")[f]
        assert np.sum(none >= 0) == 1 and np.max(none) <= 1e-9          # undamped, not damped
        X, Y = np.meshgrid(m.grid.x, m.grid.y, indexing="ij")
        k = np.flatnonzero(none >= 0)[0]
        assert (X[f][k], Y[f][k]) == (0.0, 0.0)
        fixed, rd, pss = _z(m, "lead_lag_fixed")[f], _z(m, "lead_lag_redesigned")[f], _z(m, "pss")[f]
        assert np.mean(fixed >= 0.1) < 0.5 < 0.8 < np.nanmean(rd >= 0.1)  # under a half, over 4/5
        weak = fixed < 0.1                                                 # lower wind and loading
        assert np.median(X[f][weak]) < POINTS[name].Pw and np.median(Y[f][weak]) < POINTS[name].P
        assert np.nanmax(rd - fixed) > 0 and np.nanmin(rd - fixed) < 0     # a target, not a max
        near = np.mean(pss >= rd - 0.01)
        assert near > (1 / 3 if name == "light" else 1 / 2)
    assert "over a third (light) to a half (heavy)" in prose


def test_the_pss_is_weak_only_where_the_generator_carries_almost_no_load(verdict) -> None:
    for name, bound in (("light", 0.10), ("heavy", 0.02)):
        m = verdict.small_signal[name]
        _, Y = np.meshgrid(m.grid.x, m.grid.y, indexing="ij")
        bad = m.feasible & (_z(m, "pss") < 0)
        assert bad.any() and np.max(Y[bad]) <= bound + 0.005
    # the exciter's torque lever: dPe/dE'q at P = 0.02 under a fifth of its value at P = 0.4
    k2 = {}
    for P in (0.02, 0.4):
        lin = om.linearize(om.solve_operating_point(om.SystemParams(), om.OperatingConditions(
            P=P, Vt=1.0, Pw=0.9, Qw=0.1)))
        k2[P] = abs(lin.C[lin.outputs.index("Pe"), I_EQ])
    assert k2[0.02] < 0.2 * k2[0.4]


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def test_the_cct_statements(verdict, text) -> None:
    prose = " ".join(text.split())
    light, heavy = verdict.cct["light"], verdict.cct["heavy"]
    shares = []
    for tm in (light, heavy):
        none, fixed, rd, pss = (_c(tm, n) for n in ("none", "lead_lag_fixed", "lead_lag_redesigned",
                                                     "pss"))
        assert np.mean(fixed > none) > 0.5 and not np.any(fixed < none)   # most cells, never shorter
        shares.append(np.mean(fixed > none))
        gain = np.nanmedian((fixed - none) / none)
        assert 0.035 <= gain < 0.045                                        # "by 4 %"
        assert abs(np.nanmedian(rd) - np.median(fixed)) <= 0.006 + 1e-12    # "at most 6 ms"
        assert np.nanmean(rd > fixed) < 0.1
        assert np.nansum(tm.cct_undecided[:, tm.feasible]) == 0         # every run decided
    assert (f"lengthens it over no controller in most cells ({_pct(shares[0])} at light, "
            f"{_pct(shares[1])} at heavy) and shortens it in none, by 4 %") in prose
    assert "changes its median CCT by at most 6 ms" in prose
    assert np.mean(_c(light, "pss") > _c(light, "lead_lag_fixed")) > 0.5
    assert np.mean(_c(heavy, "pss") < _c(heavy, "lead_lag_fixed")) > np.mean(
        _c(heavy, "pss") > _c(heavy, "lead_lag_fixed"))


def _z_post(tm, name):
    return tm.post_fault_zeta_min[list(tm.controllers).index(name)][tm.feasible]


def test_the_post_fault_statements(verdict, text) -> None:
    prose = " ".join(text.split())
    light, heavy = verdict.cct["light"], verdict.cct["heavy"]
    grows = [_pct(np.mean(_z_post(tm, "none") < -ZETA_TOL)) for tm in (light, heavy)]
    assert grows[0] == grows[1]                                             # "at both points"
    assert f"small-signal unstable in {grows[0]} of the cells at both points" in prose
    assert f"(no controller: ζ_min < 0 in {grows[0]} of the cells)" in prose
    for tm in (light, heavy):
        assert not np.any(_z_post(tm, "lead_lag_fixed") < -ZETA_TOL)
        assert not np.any(_z_post(tm, "lead_lag_redesigned") < -ZETA_TOL)
    assert (f"unstable in {_pct(np.mean(_z_post(light, 'pss') < -ZETA_TOL))} (light) and "
            f"{_pct(np.mean(_z_post(heavy, 'pss') < -ZETA_TOL))} (heavy)") in prose
    assert (f"unstable in {_pct(np.mean(_z_post(light, 'neural') < -ZETA_TOL))} of the light map's cells "
            "and in none of the heavy map's") in prose
    assert not np.any(_z_post(heavy, "neural") < -ZETA_TOL)
    for tm in (light, heavy):
        neural, fixed = _c(tm, "neural"), _c(tm, "lead_lag_fixed")
        ok = np.isfinite(neural) & np.isfinite(fixed)
        assert np.mean(neural[ok] < fixed[ok]) > 0.6 and not np.any(neural[ok] > fixed[ok])
    assert "a longer one nowhere (0.0 % at both)" in prose


def test_the_transient_cct_does_not_depend_on_the_window(verdict, text) -> None:
    """Issue 21's condition: the CCTs with a 10, 20 and 30 s window agree within the CCT
    tolerance, at the Table 1 points and the reviewed cell, for every controller; the old
    criterion does not where the post-fault point is unstable."""
    tol = verdict.cct["light"].tol
    assert len(verdict.window) == 12
    for r in verdict.window:
        tr = [r.cct[("transient", W)] for W in (10.0, 20.0, 30.0)]
        old = [r.cct[("window", W)] for W in (10.0, 20.0, 30.0)]
        assert max(tr) - min(tr) <= tol, (r.where, r.controller, tr)
        assert old[0] >= old[1] >= old[2] and min(tr) >= old[0] - tol
        if r.post_fault_zeta_min < 0:
            assert old[0] - old[2] > tol                       # falls with the window
        if r.post_fault_zeta_min >= 0.1 and r.controller != "neural":
            assert old == tr                                   # a damped point: they agree
    reviewed = {r.controller: r for r in verdict.window if r.where == "reviewed cell"}
    assert [round(reviewed["none"].cct[("window", W)], 3) for W in (10.0, 20.0, 30.0)] == [
        0.660, 0.258, 0.094]
    assert "no controller at the reviewed cell: 0.660 / 0.258 / 0.094 s" in " ".join(text.split())


def test_the_late_losses_after_the_swings(verdict, text) -> None:
    """The reviewed cell's fixed lead-lag: a 0.3 s fault decays, a 0.7 s one passes both swings
    and slips a pole near 20 s with the command clipped most of the run; the heavy point's
    neural controller (frozen ζ_min 0.229) slips at 7 s after a 0.28 s fault, after its swings."""
    from owpp_model.atlas import FaultSpec
    from owpp_model.atlas.swing import swing_verdict

    prose = " ".join(text.split())
    assert "survives a 0.3 s fault with a decaying oscillation" in prose
    assert "until a pole slips near 20 s" in prose and "a 0.28 s fault slips a pole at 7 s" in prose
    p = om.SystemParams()
    reviewed = {r.controller: r for r in verdict.window if r.where == "reviewed cell"}
    cond = reviewed["lead_lag_fixed"].conditions
    op = om.solve_operating_point(p, cond)
    ll = verdict.cct["light"].design.lead_lag
    short = om.simulate(op, FaultSpec(t_end=30.0).scenario(p.f0, 0.3), ll)
    w = short.y["omega"]
    assert short.status == "ok" and np.max(np.abs(w[short.t > 25])) < 0.2 * np.max(np.abs(w[short.t > 3]))
    long = om.simulate(op, FaultSpec(t_end=30.0).scenario(p.f0, 0.7), ll)
    assert long.status == "pole_slip" and 18.0 < long.t[-1] < 22.0
    assert swing_verdict(long.t, long.y["omega"], 1.7, long.status)["transient_stable"] == 1.0
    assert np.mean(long.y["u_cmd"] != long.y["u"]) > 0.5                  # clipped most of the run
    assert f"lead-lag (ζ_min {reviewed['lead_lag_fixed'].post_fault_zeta_min:.3f})" in prose
    heavy = {r.controller: r for r in verdict.window if r.where == "heavy"}
    assert f"frozen ζ_min {heavy['neural'].post_fault_zeta_min:.3f}" in prose
    nn = verdict.cct["heavy"].design.neural.online()
    run = om.simulate(om.solve_operating_point(p, om.HEAVY), FaultSpec().scenario(p.f0, 0.28), nn)
    assert run.status == "pole_slip" and abs(run.t[-1] - 7.0) < 0.05
    assert swing_verdict(run.t, run.y["omega"], 1.28, run.status)["transient_stable"] == 1.0


def test_the_swing_verdict_comes_within_a_swing_and_a_half(verdict) -> None:
    """docs/atlas.md: in the maps, every study-fault run that swings back reaches its back swing
    within 2.6 s of clearing."""
    atlas_md = " ".join((DOC.parent / "atlas.md").read_text(encoding="utf-8").split())
    assert "every study-fault run that swings back reaches its back swing within 2.6 s of clearing" \
        in atlas_md
    for tm in verdict.cct.values():
        f = tm.feasible
        ok, sw = tm.transient_stable[:, f], tm.swing_t_s[:, f]
        back = (ok == 1) & (sw < tm.fault.t_end - 1e-9)            # decided at an extremum
        assert back.sum() > 0.95 * np.isfinite(ok).sum()
        clear = tm.fault.t + tm.fault.cycles / om.SystemParams().f0
        assert np.max(sw[back] - clear) < 2.6
