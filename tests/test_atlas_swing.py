"""Transient stability that does not depend on the window (atlas/swing.py, atlas/window.py) and
the post-fault equilibrium's small-signal stability beside it (atlas/post_fault.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model.analysis.eigen import damping_ratio
from owpp_model.atlas import FaultSpec, atlas_grid, design_controllers, solve_cells
from owpp_model.atlas.grid import AtlasError
from owpp_model.atlas.post_fault import post_fault_zeta_min
from owpp_model.atlas.small_signal import small_signal_map, with_neural
from owpp_model.atlas.swing import OMEGA_BAND, swing_verdict
from owpp_model.atlas.transient import CCT_TOL_S
from owpp_model.atlas.window import window_ccts
from owpp_model.controllers.lead_lag.controller import describe_loop

P, O = om.SystemParams(), om.ModelOptions()
T = np.arange(0.0, 10.0, 0.01)


def test_a_swinging_run_is_decided_at_its_back_swing() -> None:
    """Δω = 0.01 cos(π (t - 1)) after clearing at 1 s: δ has extrema at 1.5 s and 2.5 s."""
    w = np.where(T < 1.0, 0.01, 0.01 * np.sin(2 * np.pi * 0.5 * (T - 1.0) + np.pi / 2))
    v = swing_verdict(T, w, 1.0, "ok")
    assert v["transient_stable"] == 1.0 and v["extrema"] == 2
    assert v["swing_t_s"] == pytest.approx(2.5, abs=0.011)   # the second sign change
    # the same run stopped by a pole slip before its back swing: not transiently stable
    stop = T < 2.0
    v = swing_verdict(T[stop], w[stop], 1.0, "pole_slip")
    assert v["transient_stable"] == 0.0 and v["extrema"] == 1 and v["swing_t_s"] == T[stop][-1]
    # a slip after the back swing does not change the verdict (the growth is question (b))
    late = T < 8.0
    assert swing_verdict(T[late], w[late], 1.0, "pole_slip")["transient_stable"] == 1.0


def test_no_extremum_is_undecided_and_an_aperiodic_return_is_stable() -> None:
    rising = np.full(T.size, 0.01)
    assert math.isnan(swing_verdict(T, rising, 1.0, "ok")["transient_stable"])
    assert swing_verdict(T, rising, 1.0, "diverged")["transient_stable"] == 0.0
    still = np.where(T < 1.0, 0.01, 1e-18)                          # nothing swings after clearing
    assert swing_verdict(T, still, 1.0, "ok")["transient_stable"] == 1.0
    once = np.where(T < 2.0, 0.01, -0.01 * np.exp(-(T - 2.0)))      # one extremum, then creeps back
    assert swing_verdict(T, once, 1.0, "ok") == {"transient_stable": 1.0, "swing_t_s": T[-1],
                                                 "extrema": 1}


def test_chatter_inside_the_band_is_not_an_extremum() -> None:
    w = np.where(T < 2.0, 0.01, 0.3 * OMEGA_BAND * np.sign(np.sin(50 * T)))
    v = swing_verdict(T, w, 1.0, "ok")
    assert v["extrema"] == 0 and math.isnan(v["transient_stable"])


@pytest.fixture(scope="module")
def reviewed():
    """The issue-21 review's light cell (12 × 12 CCT grid around the light point: ix 5, iy 2)."""
    g = atlas_grid(P, om.LIGHT, O, x="Pw", y="P", n_x=12, n_y=12)
    cond = g.conditions([5 * 12 + 2])[0]
    assert (round(cond.Pw, 3), round(cond.P, 3)) == (0.456, 0.092)
    return cond


def test_the_transient_cct_does_not_depend_on_the_window_and_the_old_one_did(reviewed) -> None:
    """At the reviewed cell and the heavy point, none and the fixed lead-lag: the transient CCT
    agrees within the tolerance at 10, 20 and 30 s; synchronism to t_end falls with the window."""
    d = design_controllers(P, om.LIGHT, O)
    pairs = [(om.solve_operating_point(P, c, O), ctrl) for c in (reviewed, om.HEAVY)
             for ctrl in (None, d.lead_lag)]
    got = window_ccts(pairs, FaultSpec())
    for k in range(len(pairs)):
        tr = [got[("transient", W)][k]["cct_s"] for W in (10.0, 20.0, 30.0)]
        assert max(tr) - min(tr) <= CCT_TOL_S and all(
            got[("transient", W)][k]["cct_undecided"] == 0 for W in (10.0, 20.0, 30.0))
        old = [got[("window", W)][k]["cct_s"] for W in (10.0, 20.0, 30.0)]
        assert old[0] >= old[1] >= old[2]                  # a longer window: a shorter "CCT"
        assert tr[0] >= old[0] - CCT_TOL_S                 # slipping later is not slipping first
    none_old = [got[("window", W)][0]["cct_s"] for W in (10.0, 20.0, 30.0)]
    assert none_old[0] - none_old[2] > 0.5                 # the review's 0.66 / 0.26 / 0.09 s


def test_just_above_the_transient_cct_the_slip_is_in_the_first_swings(reviewed) -> None:
    """The fault one tolerance longer than the CCT slips before the back swing, within 3 s of
    clearing; the fault of the CCT passes both extrema."""
    op = om.solve_operating_point(P, reviewed, O)
    fault = FaultSpec()
    cct = window_ccts([(op, None)], fault, windows=(10.0,), criteria=("transient",))
    c = cct[("transient", 10.0)][0]["cct_s"]
    above = om.simulate(op, fault.scenario(P.f0, c + CCT_TOL_S), None)
    assert above.status == "pole_slip" and above.t[-1] < fault.t + c + 3.0
    at = om.simulate(op, fault.scenario(P.f0, c), None)
    assert swing_verdict(at.t, at.y["omega"], fault.t + c, at.status)["extrema"] == 2
    with pytest.raises(AtlasError, match="criterion"):
        window_ccts([(op, None)], fault, criteria=("first",))


def test_the_post_fault_zeta_min_is_the_closed_loop_of_the_point(reviewed) -> None:
    """post_fault_zeta_min: the continuous closed loop of describe_loop for the lead-lag and the
    PSS, the open loop for none, the frozen network's loop for the online neural controller."""
    d = with_neural(design_controllers(P, om.LIGHT, O), P)
    states = solve_cells(P, O, [reviewed, om.HEAVY])
    names = ("none", "pss", "lead_lag_fixed", "neural", "neural_frozen")
    ss = small_signal_map(P, O, states, d, names)
    z = post_fault_zeta_min(P, O, states, d, ss)
    for k, cond in enumerate((reviewed, om.HEAVY)):
        lin = om.linearize(om.solve_operating_point(P, cond, O))
        assert z[1, k] == pytest.approx(describe_loop(lin, d.pss)["zeta_min"], abs=1e-9)
        assert z[2, k] == pytest.approx(describe_loop(lin, d.lead_lag)["zeta_min"], abs=1e-9)
        assert z[0, k] == pytest.approx(np.min(damping_ratio(np.linalg.eigvals(lin.A))), abs=1e-9)
        assert z[3, k] == z[4, k] and math.isfinite(z[3, k])
    assert z[0, 0] < 0                    # the open loop grows: why the old CCT fell with the window
    alone = small_signal_map(P, O, states, d, ("neural",))
    np.testing.assert_array_equal(post_fault_zeta_min(P, O, states, d, alone)[0], z[4])


def test_nothing_swings_at_the_unloaded_generator() -> None:
    """docs/atlas.md: at Pw = P = 0 the fault does not accelerate the rotor (|Δω| stays inside
    the band), and the run counts as transiently stable."""
    op = om.solve_operating_point(P, om.OperatingConditions(P=0.0, Vt=1.0, Pw=0.0, Qw=0.1), O)
    res = om.simulate(op, FaultSpec().scenario(P.f0, 0.5), None)
    assert res.status == "ok" and np.max(np.abs(res.y["omega"])) < OMEGA_BAND
    assert swing_verdict(res.t, res.y["omega"], 1.5, res.status)["transient_stable"] == 1.0
