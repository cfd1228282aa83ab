"""docs/reproduction.md, claim 3 over the operating range: the atlas tables equal the model's,
and every statement of the text is checked on the maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model.model.variables import I_EQ
from owpp_model.paper.claim3_atlas import POINTS, ZETA_TOL, atlas_verdict, verdict_tables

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


def _redesign_without_delay_and_missed_targets(m):
    """The map's re-design at its feasible cells recomputed with the design's measurement delay
    and without it (both on the sampled loop), and, at each cell where the delayed re-design misses
    its target, the EM mode's ζ and the loop's ζ_min over a grid of gains (81, ±4 e-folds around
    the re-design's gain)."""
    from owpp_model.analysis.eigen import damping_ratio
    from owpp_model.atlas.grid import solve_cells
    from owpp_model.atlas.loop import lead_lag_ss, loop_modes, plant_pairs, sampled_loops
    from owpp_model.atlas.redesign import redesign_lead_lag
    from owpp_model.controllers.sampled_loop import delay_samples, s_plane, zoh
    from owpp_model.model.options import ModelOptions

    p, o, d = om.SystemParams(), ModelOptions(), m.design
    conds = [c for c, ok in zip(m.grid.conditions(), m.feasible.ravel(), strict=True) if ok]
    st = solve_cells(p, o, conds)
    plant = plant_pairs(p, o, st.x0, st.u0, [(d.input, d.output)])
    A, (b, c, dd) = plant.A, plant.pairs[(d.input, d.output)]
    ol = loop_modes(A)
    rd = redesign_lead_lag(A, b, c, dd, ol, d.zeta, d.Tw, Ts=d.Ts, Td=d.lead_lag.Td)
    rd0 = redesign_lead_lag(A, b, c, dd, ol, d.zeta, d.Tw, Ts=d.Ts, Td=0.0)
    miss = np.flatnonzero(~rd.reached & np.isfinite(rd.K))
    Phi, Gamma = zoh(A[miss], b[miss], d.Ts)
    stages = np.stack([np.stack([rd.T1[miss], rd.T2[miss]], -1)] * 2, axis=1)
    grid = np.linspace(-4.0, 4.0, 81)
    z_em, z_min = np.empty((miss.size, grid.size)), np.empty((miss.size, grid.size))
    for j, g in enumerate(grid):
        M = sampled_loops(Phi, Gamma, c[miss], dd[miss],
                          *lead_lag_ss(rd.K[miss] * np.exp(g), d.Tw, stages),
                          d.Ts, delay_samples(d.lead_lag.Td, d.Ts))
        modes = loop_modes(M, to_s=lambda z: s_plane(z, d.Ts))
        z_em[:, j], z_min[:, j] = damping_ratio(modes.em), modes.zeta_min
    return rd, rd0, z_em, z_min


def test_the_small_signal_statements(verdict, text) -> None:
    prose = " ".join(text.split())
    assert "the EM mode is unstable in every cell but one" in prose
    shares = {k: [] for k in ("fixed", "rd", "reach", "reach0", "gain", "loss", "near", "ge")}
    for name, m in verdict.small_signal.items():
        f = m.feasible
        none = _z(m, "none")[f]
        assert np.sum(none >= 0) == 1 and np.max(none) <= 1e-9          # undamped, not damped
        X, Y = np.meshgrid(m.grid.x, m.grid.y, indexing="ij")
        k = np.flatnonzero(none >= 0)[0]
        assert (X[f][k], Y[f][k]) == (0.0, 0.0)
        fixed, rd, pss = _z(m, "lead_lag_fixed")[f], _z(m, "lead_lag_redesigned")[f], _z(m, "pss")[f]
        reached = m.redesign_reached[f]
        shares["fixed"].append(np.mean(fixed >= 0.1))
        shares["rd"].append(np.mean(rd[np.isfinite(rd)] >= 0.1))         # of the designed cells
        shares["reach"].append(np.mean(reached))
        weak = fixed < 0.1                                                 # lower wind and loading
        assert np.median(X[f][weak]) < POINTS[name].Pw and np.median(Y[f][weak]) < POINTS[name].P
        d = rd - fixed
        assert np.nanmax(d) > 0 and np.nanmin(d) < 0                       # a target, not a max
        lose = d <= -0.05
        assert lose.any() and not np.any(lose & reached)                   # all where it misses
        shares["gain"].append(np.nanmean(d >= 0.05))
        shares["loss"].append(np.nanmean(lose))
        near = np.mean(pss >= rd - 0.01)
        assert near > (1 / 3 if name == "light" else 1 / 2)
        shares["near"].append(near)
        shares["ge"].append(np.mean(pss >= fixed))
        # where the re-design misses: the EM mode can be given the target, another mode is then
        # unstable; without the measurement delay the same re-design reaches it more often
        rd_cells, rd0, z_em, z_min = _redesign_without_delay_and_missed_targets(m)
        np.testing.assert_array_equal(rd_cells.reached, reached)
        assert np.all(np.max(z_em, axis=1) >= 0.15)
        assert not np.any((z_em >= 0.15) & (z_min > 0))
        shares["reach0"].append(np.mean(rd0.reached))
        assert shares["reach0"][-1] > shares["reach"][-1]
    s = {k: [_pct(x) for x in v] for k, v in shares.items()}
    assert (f"reaches ζ_min ≥ 0.1 in only {s['fixed'][0]} (light) and {s['fixed'][1]} (heavy) of "
            f"the cells; re-designed in every cell it reaches {s['rd'][0]} and {s['rd'][1]}") in prose
    assert (f"it misses its target ζ 0.15 in {_pct(1 - shares['reach'][0])} and "
            f"{_pct(1 - shares['reach'][1])} of the cells") in prose
    assert (f"without the delay the same re-design reaches its target in {s['reach0'][0]} and "
            f"{s['reach0'][1]} of the cells, against {s['reach'][0]} and {s['reach'][1]} "
            "with it") in prose
    assert f"The re-design gains at least 0.05 in {s['gain'][0]} and {s['gain'][1]} of the cells" in prose
    assert f"re-designing loses at least 0.05 in {s['loss'][0]} and {s['loss'][1]} of the cells" in prose
    assert (f"in {s['near'][0]} (light) and {s['near'][1]} (heavy) of the cells, and at least as "
            f"damped as the fixed lead-lag in {s['ge'][0]} and {s['ge'][1]}") in prose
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
    shares, longer, shorter, med = [], [], [], []
    for tm in (light, heavy):
        none, fixed, rd, pss = (_c(tm, n) for n in ("none", "lead_lag_fixed", "lead_lag_redesigned",
                                                     "pss"))
        assert np.mean(fixed > none) > 0.5 and not np.any(fixed < none)   # most cells, never shorter
        shares.append(np.mean(fixed > none))
        gain = np.nanmedian((fixed - none) / none)
        assert 0.035 <= gain < 0.045                                        # "by 4 %"
        assert abs(np.nanmedian(rd) - np.median(fixed)) <= 0.006 + 1e-12    # "at most 6 ms"
        ok = np.isfinite(rd)
        longer.append(_pct(np.mean(rd[ok] > fixed[ok])))
        shorter.append(_pct(np.mean(rd[ok] < fixed[ok])))
        med.append((np.median(fixed), np.median(none), np.median(rd[ok]), np.median(pss)))
        assert np.nansum(tm.cct_undecided[:, tm.feasible]) == 0         # every run decided
    assert (f"lengthens it over no controller in most cells ({_pct(shares[0])} at light, "
            f"{_pct(shares[1])} at heavy) and shortens it in none, by 4 %") in prose
    assert (f"({med[0][0]:.3f} against {med[0][1]:.3f} s median at light, {med[1][0]:.3f} against "
            f"{med[1][1]:.3f} s at heavy)") in prose
    assert "changes its median CCT by at most 6 ms" in prose
    assert (f"({med[0][2]:.3f} against {med[0][0]:.3f} s at light, {med[1][2]:.3f} against "
            f"{med[1][0]:.3f} s at heavy)") in prose
    assert (f"lengthens it in only {longer[0]} and {longer[1]} of the cells and shortens it in "
            f"{shorter[0]} and {shorter[1]}") in prose
    pl, fl = _c(light, "pss"), _c(light, "lead_lag_fixed")
    ph, fh = _c(heavy, "pss"), _c(heavy, "lead_lag_fixed")
    assert np.mean(pl > fl) > 0.5 and np.mean(ph < fh) > np.mean(ph > fh)
    assert (f"The PSS gives the longest CCTs at light (median {med[0][3]:.3f} s, longer than the "
            f"lead-lag in {_pct(np.mean(pl > fl))} of cells) but not at heavy (longer in "
            f"{_pct(np.mean(ph > fh))}, shorter in {_pct(np.mean(ph < fh))})") in prose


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
    neural, fixed = _c(light, "neural"), _c(light, "lead_lag_fixed")
    ok = np.isfinite(neural) & np.isfinite(fixed)
    assert np.mean(neural[ok] < fixed[ok]) > 0.6 and not np.any(neural[ok] > fixed[ok])
    assert (f"allows a shorter fault than the fixed lead-lag in {_pct(np.mean(neural[ok] < fixed[ok]))} "
            "of the light map's cells and a longer one in none, by little (median CCT "
            f"{np.median(neural[ok]):.3f} against {np.median(fixed[ok]):.3f} s)") in prose
    neural, fixed = _c(heavy, "neural"), _c(heavy, "lead_lag_fixed")
    ok = np.isfinite(neural) & np.isfinite(fixed)
    gap = neural[ok] - fixed[ok]
    assert not np.any(gap < 0) and 0 < np.max(gap) < heavy.tol          # a tie within the tolerance
    assert np.median(neural[ok]) == np.median(fixed[ok])
    assert (f"longer in {_pct(np.mean(gap > 0))} of the cells, by at most {1e3 * np.max(gap):.1f} ms, "
            f"less than the CCT search's {1e3 * heavy.tol:.0f} ms tolerance, and shorter in none "
            f"(median {np.median(fixed[ok]):.3f} s for both)") in prose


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
    neural controller has no late loss (its CCT is the same by both criteria at every window)."""
    from owpp_model.atlas import FaultSpec
    from owpp_model.atlas.swing import swing_verdict

    prose = " ".join(text.split())
    assert "survives a 0.3 s fault with a decaying oscillation" in prose
    assert "until a pole slips near 20 s" in prose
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
    heavy = {r.controller: r for r in verdict.window if r.where == "heavy"}["neural"]
    old = [heavy.cct[("window", W)] for W in (10.0, 20.0, 30.0)]
    assert old == [heavy.cct[("transient", W)] for W in (10.0, 20.0, 30.0)] and len(set(old)) == 1
    assert (f"The neural controller at the heavy point (frozen ζ_min {heavy.post_fault_zeta_min:.3f}) "
            f"shows no such loss: its CCT is {old[0]:.3f} s by both criteria at every window") in prose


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
