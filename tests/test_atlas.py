"""The atlas library: the batched small-signal map against one-cell computations, infeasible
cells, the per-cell re-design, and the CCT bisection."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model import atlas
from owpp_model.analysis.eigen import damping_ratio, em_mode
from owpp_model.atlas.loop import lead_lag_ss, loop_matrices
from owpp_model.controllers.lead_lag.controller import (
    closed_loop_A,
    compensation,
    residue_lead_lag,
    series_ss,
)
from owpp_model.controllers.sampled_loop import sampled_loop

P = om.SystemParams()
O = om.ModelOptions()


@pytest.fixture(scope="module")
def small_map():
    """A 6 x 5 Pw x P grid reaching past the modulation limit, design point LIGHT on the grid."""
    grid = atlas.AtlasGrid("Pw", np.array([0.4, 0.6, 0.9, 1.1, 1.3, 1.45]), "P",
                           np.array([0.1, 0.2, 0.3, 0.4, 0.5]), om.LIGHT)
    design = atlas.design_controllers(P, om.LIGHT, O)
    states = atlas.solve_cells(P, O, grid.conditions())
    return grid, design, states, atlas.small_signal_map(P, O, states, design)


def _one_cell(cond: om.OperatingConditions, ctrl) -> tuple[float, complex]:
    """ζ_min and the EM eigenvalue of one cell, computed as the one-point pipeline does: the
    sampled, delayed loop (its EM mode followed from the open loop's)."""
    lin = om.linearize(om.solve_operating_point(P, cond, O))
    if ctrl is None:
        em, ev = em_mode(lin.A, lin.states.index("delta"), lin.states.index("omega"))
        return float(damping_ratio(ev).min()), em
    loop = sampled_loop(lin, ctrl)
    return loop.zeta_min, loop.em


def test_the_grid_holds_the_design_point_and_an_infeasible_corner(small_map) -> None:
    grid, _, states, _ = small_map
    assert grid.shape == (6, 5) and grid.cell_of(om.LIGHT) is not None
    assert states.ok.any() and not states.ok.all()


def test_batched_zeta_min_and_em_equal_the_one_cell_computation(small_map) -> None:
    grid, design, states, m = small_map
    cells = np.flatnonzero(states.ok)[[0, 3, -1]]
    conds = grid.conditions(cells)
    for k, cond in zip(cells, conds, strict=True):
        rd = m.redesign
        ctrls = {"none": None, "pss": design.pss, "lead_lag_fixed": design.lead_lag,
                 "lead_lag_redesigned": design.lead_lag_at(rd.K[k], rd.T1[k], rd.T2[k])}
        for i, name in enumerate(m.controllers):
            zmin, em = _one_cell(cond, ctrls[name])
            assert abs(m.zeta_min[i, k] - zmin) <= 1e-10, (name, k)
            assert abs(m.em[i, k] - em) <= 1e-10 * max(1.0, abs(em)), (name, k)


def test_batched_controller_and_loop_matrices_equal_the_single_ones(small_map) -> None:
    _, design, _, m = small_map
    ll = design.lead_lag
    Ac, Bc, Cc, Dc = lead_lag_ss(np.array([ll.K]), ll.Tw, np.array([ll.stage_list]))
    ref = series_ss(ll.stage_list, ll.Tw, ll.K)
    for got, want in zip((Ac[0], Bc[0], Cc[0], Dc[0]), ref, strict=True):
        np.testing.assert_allclose(got, np.reshape(want, np.shape(got)), rtol=1e-14, atol=1e-15)
    lin = om.linearize(om.solve_operating_point(P, om.LIGHT, O))
    b, c = lin.B[:, [lin.input_index("M2")]], lin.C[[lin.output_index("delta")], :]
    got = loop_matrices(lin.A[None], b[None], c[None], np.zeros(1), Ac, Bc, Cc, Dc)[0]
    np.testing.assert_allclose(got, closed_loop_A(lin, ll), rtol=1e-13, atol=1e-13)


def test_infeasible_cells_are_nan_and_name_their_limit(small_map) -> None:
    grid, _, states, m = small_map
    bad = np.flatnonzero(~states.ok)
    assert np.isnan(m.zeta_min[:, bad]).all() and np.isnan(m.em[:, bad]).all()
    assert np.isfinite(m.zeta_min[:, states.ok]).all()
    for k, cond in zip(bad, grid.conditions(bad), strict=True):
        assert states.limits[k] in atlas.LIMITS, states.errors[k]
        with pytest.raises(om.InfeasibleOperatingPointError) as exc:
            om.solve_operating_point(P, cond, O)
        assert atlas.limit_name(str(exc.value)) == states.limits[k]
    assert all(lim == "" for lim in np.asarray(states.limits)[states.ok])


def test_the_redesign_coincides_with_the_fixed_design_at_the_design_cell(small_map) -> None:
    grid, design, _, m = small_map
    k = grid.cell_of(om.LIGHT)
    fixed, redo = m.controllers.index("lead_lag_fixed"), m.controllers.index("lead_lag_redesigned")
    assert m.zeta_min[redo, k] >= m.zeta_min[fixed, k] - 1e-12
    assert m.zeta_min[redo, k] == pytest.approx(m.zeta_min[fixed, k], abs=1e-10)
    assert m.redesign.K[k] == pytest.approx(design.lead_lag.K, rel=1e-10)
    # elsewhere the fixed design degrades; where the re-design reached its target the EM mode has it
    reached = m.redesign.reached
    assert reached.sum() >= 3
    assert np.allclose(damping_ratio(m.em[redo, reached]), design.zeta, atol=1e-8)


def test_the_batched_design_is_the_residue_design_where_it_reaches_the_target() -> None:
    for cond in (om.LIGHT, dataclasses.replace(om.LIGHT, Pw=0.6, P=0.3)):
        lin = om.linearize(om.solve_operating_point(P, cond, O))
        ref = residue_lead_lag(lin)
        assert ref.design["reached"]
        d = atlas.design_controllers(P, cond, O)
        assert d.lead_lag.K == pytest.approx(ref.K, rel=1e-8)
        np.testing.assert_allclose(d.lead_lag.stage_list, ref.stage_list, rtol=1e-10)


def test_batched_compensation_equals_the_scalar_one() -> None:
    lam = np.array([0.28 + 2.48j, -0.3 + 5.0j, 0.1 + 1.0j])
    R = np.array([0.5 - 0.2j, -1.0 + 0.1j, 0.01j])
    from owpp_model.atlas.redesign import compensation_batched

    sign, T1, T2 = compensation_batched(lam, R, 10.0)
    for k in range(lam.size):
        s, t1, t2, _ = compensation(complex(lam[k]), complex(R[k]), 10.0)
        assert (sign[k], T1[k], T2[k]) == pytest.approx((s, t1, t2), rel=1e-12)


def test_the_neural_controller_is_not_a_small_signal_controller(small_map) -> None:
    _, design, states, _ = small_map
    with pytest.raises(atlas.AtlasError, match="neural"):
        atlas.small_signal_map(P, O, states, design, ("none", "neural"))


@pytest.mark.parametrize("kwargs, word", [
    ({"x": "Pw", "y": "Pw"}, "differ"), ({"x": "Q"}, "x axis"), ({"n_x": 1}, r"\[2, 1000\]"),
    ({"x_range": (1.0, 0.5)}, "lo < hi")])
def test_bad_grids_are_refused_with_the_argument_named(kwargs, word) -> None:
    with pytest.raises(atlas.AtlasError, match=word):
        atlas.atlas_grid(P, om.LIGHT, O, **kwargs)


def test_the_cct_bracket_holds() -> None:
    """Transiently stable with a fault of CCT, not with one of CCT + tol, which slips a pole
    before its back swing."""
    op = om.solve_operating_point(P, om.HEAVY, O)
    fault, tol = atlas.FaultSpec(t=0.2, t_end=5.0), 0.01
    r = atlas.critical_clearing_time(op, fault, None, tol=tol, upper=1.5)
    assert r["cct_bound"] == "" and 0 < r["cct_s"] < 1.5 and r["cct_undecided"] == 0
    assert r["cct_runs"] == 1 + math.ceil(math.log2(1.5 / tol))
    run = atlas.transient_cell
    f0 = P.f0
    assert run(op, fault.scenario(f0, r["cct_s"]), None)["transient_stable"] == 1.0
    assert run(op, fault.scenario(f0, r["cct_s"] - tol), None)["transient_stable"] == 1.0
    lost = run(op, fault.scenario(f0, r["cct_s"] + tol), None)
    assert lost["transient_stable"] == 0.0 and lost["status"] == "pole_slip"
    assert math.isnan(lost["itae_omega"]) and math.isnan(lost["peak_ddelta_deg"])


def test_the_cct_search_reports_its_bounds() -> None:
    op = om.solve_operating_point(P, om.LIGHT, O)
    fault = atlas.FaultSpec(t=0.2, t_end=2.5)

    def always(_op, _sc, _c):
        return {"transient_stable": 1.0}

    def never(_op, _sc, _c):
        return {"transient_stable": 0.0}

    assert atlas.critical_clearing_time(op, fault, None, upper=0.4, run=always) == {
        "cct_s": 0.4, "cct_bound": "upper", "cct_runs": 1, "cct_undecided": 0}
    low = atlas.critical_clearing_time(op, fault, None, tol=0.05, upper=0.4, run=never)
    assert (low["cct_s"], low["cct_bound"]) == (0.0, "lower")
    with pytest.raises(atlas.AtlasError, match="upper bound"):
        atlas.critical_clearing_time(op, fault, None, upper=3.0)
    with pytest.raises(atlas.AtlasError, match="tolerance"):
        atlas.critical_clearing_time(op, fault, None, tol=0.0)


def test_a_transient_cell_reports_the_metrics_of_a_kept_synchronism() -> None:
    op = om.solve_operating_point(P, om.LIGHT, O)
    d = atlas.design_controllers(P, om.LIGHT, O)
    sc = atlas.FaultSpec(t=0.2, t_end=2.5, cycles=5).scenario(P.f0)
    res = atlas.transient_cell(op, sc, d.lead_lag)
    ref = om.simulate(op, sc, d.lead_lag)
    assert res["status"] == "ok" and res["synchronism"] == 1.0 and res["transient_stable"] == 1.0
    assert 0.2 + 5 / P.f0 < res["swing_t_s"] < 2.5        # decided after clearing, within the run
    for key in ("itae_omega", "peak_ddelta_deg", "time_at_limit_s"):
        assert res[key] == ref.metrics[key]


def test_a_design_point_without_a_design_is_refused_with_the_reason() -> None:
    with pytest.raises(atlas.AtlasError, match="no steady state"):
        atlas.design_controllers(P, dataclasses.replace(om.LIGHT, P=1.4), O)
    with pytest.raises(atlas.AtlasError, match="cannot act|zero"):
        atlas.design_controllers(P, dataclasses.replace(om.LIGHT, Pw=0.0, P=0.0), O)
    with pytest.raises(atlas.AtlasError, match="unknown input"):
        atlas.design_controllers(P, om.LIGHT, O, input="M9")


def test_the_lockstep_cct_equals_one_bisection_per_pair_in_few_batched_calls() -> None:
    d = atlas.design_controllers(P, om.LIGHT, O)
    ops = [om.solve_operating_point(P, c, O) for c in (om.LIGHT, om.HEAVY)]
    jobs = [(op, ctrl) for op in ops for ctrl in (None, d.lead_lag)]
    fault, tol, upper = atlas.FaultSpec(t=0.2, t_end=2.5), 0.02, 0.45
    calls: list[int] = []

    def run_many(batch):
        calls.append(len(batch))
        return [atlas.transient_cell(*job) for job in batch]

    got = atlas.critical_clearing_times(jobs, fault, tol=tol, upper=upper, run_many=run_many)
    want = [atlas.critical_clearing_time(op, fault, c, tol=tol, upper=upper) for op, c in jobs]
    assert got == want
    assert len(calls) == max(r["cct_runs"] for r in want) and calls[0] == len(jobs)
