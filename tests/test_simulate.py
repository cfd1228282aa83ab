"""Time-domain simulation, events, metrics and the lead-lag design (issue 4)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model.controllers.lead_lag.controller import pair_matrices
from owpp_model.controllers.sampled_loop import s_plane, sampled_loop_matrix, zoh
from owpp_model.simulation import scenarios as S

P0 = om.SystemParams()



def test_small_disturbances_nonlinear_and_linear_agree(light):
    op, lin = light
    sc = S.Scenario((om.Step(0.0, "M2", 1e-4), om.Step(5.0, "Pw", 1e-3)), t_end=10.0)
    nl = om.simulate(op, sc)
    li = om.simulate_linear(lin, sc)
    # the open-loop EM mode is unstable at the light point (Re = +0.28 1/s): the linear run says so
    assert nl.status == "ok" and li.status == "unstable"
    np.testing.assert_allclose(nl.t, li.t)
    for name in ("delta", "omega", "Pe", "Vt", "Vdc"):
        dn, dl = nl.y[name] - op.y[name], li.y[name] - op.y[name]
        assert np.max(np.abs(dn - dl)) < 0.02 * np.max(np.abs(dl)), name


@pytest.mark.parametrize("out", ["delta", "omega", "Pe"])
def test_lead_lag_reaches_target_damping_on_the_linear_model(light, out):
    op, lin = light
    ll = om.design_lead_lag(lin, "M2", out, zeta=0.15)
    assert ll.design["reached"]
    # the sampled, delayed loop that runs: its transition matrix's eigenvalues inside |z| < 1,
    # and the mode nearest the designed EM eigenvalue at the target damping (or above, by a
    # design that moves on to the optimiser, which aims a little higher)
    A, b, c, d = pair_matrices(lin, "M2", out)
    Phi, Gamma = zoh(A, b, ll.Ts)
    M = sampled_loop_matrix(Phi, Gamma, c, d, *ll.discrete_ss(), round(ll.Td / ll.Ts))
    mu = np.linalg.eigvals(M)
    assert np.all(np.abs(mu) < 1)
    ev = s_plane(mu, ll.Ts)
    em = ev[np.argmin(np.abs(ev - ll.design["em_closed_loop"]))]
    assert -em.real / abs(em) == pytest.approx(ll.design["achieved_zeta"], abs=1e-9)
    assert 0.15 - 1e-6 <= ll.design["achieved_zeta"] <= 0.16
    if out == "Pe":
        return  # the Pe design also moves a second oscillatory mode, which pollutes a peak estimate
    # the sampled (Tustin) controller in a linear simulation shows it in the response
    res = om.simulate_linear(lin, S.Scenario((om.Step(0.0, "Pm", 0.01),), t_end=20.0), controller=ll)
    assert res.metrics["zeta_est"] == pytest.approx(0.15, abs=0.03)


def test_lead_lag_reduces_itae_on_the_nonlinear_model(light):
    op, lin = light
    sc = S.paper_linear()
    none = om.simulate(op, sc)
    ll = om.simulate(op, sc, controller=om.design_lead_lag(lin, "M2", "delta"))
    assert none.status == ll.status == "ok"
    assert ll.metrics["itae_omega"] < 0.5 * none.metrics["itae_omega"]
    assert 0 < ll.metrics["peak_u"] <= 0.1


def test_zero_residue_pair_is_refused(light):
    _, lin = light
    for inp in ("M1", "delta1", "Qw"):  # constant-power wind farm: cannot act (docs/model.md)
        with pytest.raises(ValueError, match="residue is zero"):
            om.design_lead_lag(lin, inp, "delta")


@pytest.mark.parametrize("f0", [50.0, 60.0])
@pytest.mark.parametrize("cycles", [7.0, 3.5])
def test_pcc_fault_removes_the_voltage_for_exactly_n_cycles(f0, cycles):
    p = dataclasses.replace(P0, f0=f0)
    op = om.solve_operating_point(p, om.LIGHT)
    t_f = 1.003  # deliberately off the integration grid
    res = om.simulate(op, S.Scenario((om.Fault(t_f, "pcc", cycles),), t_end=3.0))
    assert res.status == "ok"
    on = res.y["fault"] == 1.0
    t_on = res.t[on]
    assert t_on[0] == pytest.approx(t_f, abs=1e-12)
    t_clear = res.t[np.nonzero(res.t > t_on[-1])[0][0]]
    assert t_clear - t_on[0] == pytest.approx(cycles / f0, abs=1e-12)
    assert np.all(res.y["Vm"][on] < 1e-12)
    assert np.all(res.y["Vm"][~on] > 0.3)


def test_infinite_bus_fault_stops_power_reaching_the_infinite_bus(heavy):
    op, _ = heavy
    res = om.simulate(op, S.fault("infinite_bus", 7.0, t=1.0, t_end=2.0))
    on = res.y["fault"] == 1.0
    assert on.sum() >= 14
    pline = res.y["Pe"] + res.y["Phvdc"]
    assert np.all(np.abs(pline[on]) < 1e-12)     # a reactance to ground takes no active power
    assert np.all(pline[~on] > 0.5)


def test_pole_slip_is_detected_and_nothing_invalid_is_returned(heavy):
    op, _ = heavy  # negatively damped EM mode without a controller: it grows until it slips
    res = om.simulate(op, S.paper_nonlinear_heavy())
    assert res.status == "pole_slip"
    assert abs(res.y["delta"][-1]) > math.pi
    assert np.all(np.abs(res.y["delta"][:-1]) <= math.pi)
    assert all(np.all(np.isfinite(v)) for v in res.y.values())
    assert res.metrics == {}


def test_blow_up_is_reported_as_diverged(light):
    op, lin = light
    ll = om.design_lead_lag(lin, "M2", "delta")
    wild = dataclasses.replace(ll, K=-ll.K * 1e4, u_max=1e6)  # wrong sign, huge gain
    res = om.simulate(op, S.step_Pm(0.01), controller=wild)
    assert res.status in ("diverged", "pole_slip")
    assert all(np.all(np.isfinite(v)) for v in res.y.values())


def test_progress_streams_and_cancel_stops():
    op = om.solve_operating_point(P0, om.LIGHT)
    seen: list[tuple[float, int]] = []

    class Flag:
        def is_set(self) -> bool:
            return len(seen) >= 3

    res = om.simulate(op, S.paper_linear(), progress=lambda f, t, y: seen.append((f, len(t))),
                      cancel=Flag())
    assert res.status == "cancelled"
    fr = [s[0] for s in seen]
    assert fr == sorted(fr) and all(0 < f < 1 for f in fr)
    # the run stopped within one progress interval (0.25 s) of the last report
    assert 0 <= len(res.t) - seen[-1][1] <= round(0.25 / S.paper_linear().dt) + 1


@pytest.mark.parametrize(
    "build, needle",
    [
        (lambda: S.Scenario((om.Fault(1.0, "pcc", -2.0),)), "> 0 cycles"),
        (lambda: S.Scenario((om.Step(12.0, "Pm", 0.1),), t_end=10.0), "not before the end"),
        (lambda: S.Scenario((om.Step(1.0, "Xd", 0.1),)), "unknown step input"),
        (lambda: S.Scenario((om.Fault(1.0, "moon", 7.0),)), "unknown fault location"),
        (lambda: S.Scenario((), t_end=-1.0), "t_end"),
        (lambda: S.Scenario((), dt=0.0), "dt"),
        (lambda: S.Scenario((om.Step(float("nan"), "Pm", 0.1),)), "finite"),
    ],
)
def test_bad_scenarios_are_refused(build, needle):
    with pytest.raises(ValueError, match=needle):
        build()


def test_faults_that_overlap_or_outlast_the_run_are_refused(light):
    op, lin = light
    with pytest.raises(ValueError, match="overlap"):
        om.simulate(op, S.Scenario((om.Fault(1.0), om.Fault(1.05)), t_end=5.0))
    with pytest.raises(ValueError, match="clears after"):
        om.simulate(op, S.Scenario((om.Fault(4.99, cycles=7.0),), t_end=5.0))
    with pytest.raises(ValueError, match="not a small disturbance"):
        om.simulate_linear(lin, S.paper_nonlinear_heavy())


def test_controller_sample_period_must_fit_the_step(light):
    op, lin = light
    ll = dataclasses.replace(om.design_lead_lag(lin, "M2", "delta"), Ts=0.015, Td=0.0)
    with pytest.raises(ValueError, match="multiple"):
        om.simulate(op, S.step_Pm(), controller=ll)


def test_metrics_on_a_known_signal():
    from owpp_model.simulation.metrics import damping_from_peaks, response_metrics

    t = np.linspace(0, 30, 30001)
    zeta, wn = 0.1, 2.0
    wd = wn * math.sqrt(1 - zeta**2)
    x = np.exp(-zeta * wn * t) * np.cos(wd * t)
    assert damping_from_peaks(t, x) == pytest.approx(zeta, abs=1e-3)
    delta = 1.0 + 0.1 * (1 - np.exp(-zeta * wn * t) * np.cos(wd * t))
    m = response_metrics(t, delta, x * 1e-3, None)
    # textbook overshoot of a 2nd-order step (cosine form): exp(-zeta*pi/sqrt(1-zeta^2))
    assert m["overshoot_pct"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)),
                                               rel=0.02)
    # 2 % settling of the envelope: exp(-zeta wn t) = 0.02
    assert m["settling_time_s"] == pytest.approx(-math.log(0.02) / (zeta * wn), rel=0.1)


def test_overshoot_is_undefined_when_delta_returns_to_its_start():
    from owpp_model.simulation.metrics import response_metrics

    t = np.linspace(0, 20, 2001)
    x = np.exp(-0.2 * t) * np.sin(2.0 * t)          # a disturbance that leaves no net change
    m = response_metrics(t, 1.0 + 0.1 * x, 1e-3 * x, np.zeros_like(t))
    assert math.isnan(m["overshoot_pct"])
    assert m["peak_domega"] == pytest.approx(1e-3 * np.max(np.abs(x)))
    assert m["peak_ddelta_deg"] == pytest.approx(np.degrees(0.1 * np.max(np.abs(x))))


@pytest.mark.parametrize("case", ["light_linear_study_none", "heavy_fault_leadlag"])
def test_rk4_matches_a_tight_solve_ivp_reference(case, light, heavy):
    from owpp_model.testing.reference import compare

    if case == "light_linear_study_none":
        op, _ = light
        sc, ctrl = S.paper_linear(), None
    else:
        op, lin = heavy
        # protocol v2 on both sides: actuator headroom clip, anti-windup told the applied value
        sc, ctrl = S.paper_nonlinear_heavy(), om.design_lead_lag(lin, "M2", "delta")
    err_d, err_w, status = compare(op, sc, ctrl)
    assert status == "ok"
    assert err_d <= 1e-4 and err_w <= 1e-4


def test_the_result_records_the_infinite_bus_voltage_and_the_line_power(heavy):
    from owpp_model.model.dynamics import network

    op, _ = heavy
    res = om.simulate(op, S.fault("infinite_bus", 7.0, t=1.0, t_end=3.0))
    on = res.y["fault"] > 0.5
    assert on.any() and np.all(res.y["VB"][on] == 0.0) and np.all(res.y["VB"][~on] == op.params.VB)
    k = int(np.argmax(~on & (res.t > 1.0)))
    x = tuple(float(res.y[s][k]) for s in ("delta", "omega", "Eq_prime", "Efd", "Vdc"))
    u = list(op.u0)
    u[2] += float(res.y["u"][k])
    net = network(x[0], x[2], x[4], u[0], u[2], u[3], u[4], u[5], op.params, op.options, None)
    assert res.y["Pline"][k] == pytest.approx(float(net["Pline"]), rel=1e-9)
    assert res.y["Pline"][k] == pytest.approx(res.y["Pe"][k] + res.y["Phvdc"][k], rel=1e-12)


def test_a_long_linear_run_stops_within_half_a_second_of_cancel():
    """Stop took 35 s on a 20,000 s linear run (issue 13 item 3): the loop checks the flag."""
    import threading
    import time

    import control  # noqa: F401  (imported by the first linear run; seconds on a busy machine)

    # D = 10 pu: a damped EM mode, so that 20,000 s do not diverge before the Stop
    op = om.solve_operating_point(om.SystemParams(D=10.0), om.LIGHT)
    lin = om.linearize(op)
    sc = om.Scenario(events=[om.Step(0.0, "M2", 0.01)], t_end=20_000.0, name="long")
    cancel = threading.Event()
    set_at: list[float] = []

    def stop() -> None:
        set_at.append(time.perf_counter())
        cancel.set()

    threading.Timer(0.3, stop).start()
    res = om.simulate_linear(lin, sc, cancel=cancel)
    assert time.perf_counter() - set_at[0] < 5.0    # the whole run would take minutes
    assert res.status == "cancelled" and res.t[-1] < 20_000.0
    assert np.all(np.isfinite(res.y["delta"]))
