"""Control engineering (issue 11): actuators, anti-windup, optimised lead-lag, PSS, metrics."""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model.model import actuators as act
from owpp_model.simulation import scenarios as S

P0 = om.SystemParams()



class Recorder:
    """A protocol-v2 controller with a fixed command sequence that records what it is told."""

    def __init__(self, input: str, output: str, cmd: float, u_min: float = -0.1, u_max: float = 0.1):
        self.input, self.output, self.Ts = input, output, 0.01
        self.u_min, self.u_max, self.cmd = u_min, u_max, cmd
        self.told: list[float] = []

    def reset(self) -> None:
        self.told = []

    def step(self, y: float, omega: float) -> float:
        return self.cmd

    def applied(self, u: float) -> None:
        self.told.append(u)


# ---------------------------------------------------------------- actuators

def test_headroom_of_each_actuator_at_the_heavy_point(heavy):
    op, _ = heavy
    down, up = act.headroom(op, "M2")
    assert up == pytest.approx(P0.M_max - op.u["M2"]) and 0 < up < 0.03
    assert down == pytest.approx(op.u["M2"] - act.M_MIN)
    assert act.headroom(op, "Pw") == (pytest.approx(op.u["Pw"]), 0.0)   # curtailment only
    assert act.headroom(op, "Upss") == (pytest.approx(-act.UPSS_MIN), pytest.approx(act.UPSS_MAX))
    d, u = act.headroom(op, "delta2")
    assert d == pytest.approx(u) and d == pytest.approx(act.I_MARGIN * P0.X2 / (0.5 * op.u["M2"] * 2.0))
    lo, hi = act.actuator_range(op, "Qw")
    assert hi == pytest.approx(math.sqrt(act.S_WIND**2 - op.u["Pw"] ** 2)) and lo == -hi
    with pytest.raises(ValueError, match="unknown input"):
        act.headroom(op, "Xd")


def test_headroom_warning_names_the_limit_only_where_there_is_none(heavy):
    op, _ = heavy
    msg = act.headroom_warning(op, "M2")
    assert msg is not None and "M2" in msg and "up by only" in msg and "down" not in msg.split(":")[0]
    assert "up by only 0" in act.headroom_warning(op, "Pw")
    assert act.headroom_warning(op, "Upss", act.UPSS_MIN, act.UPSS_MAX) is None
    assert act.headroom_warning(op, "delta2", -0.04, 0.04) is None
    assert "down by only" in act.headroom_warning(op, "delta2", -0.1, 0.1)   # ±0.048 rad of room


def test_simulator_clips_to_the_headroom_and_tells_the_controller(heavy):
    op, lin = heavy
    rec = Recorder("M2", "delta", cmd=0.08)          # asks for more than the 0.021 of room above
    for res in (om.simulate(op, S.step_Pm(0.01, t_end=2.0), rec),
                om.simulate_linear(lin, S.step_Pm(0.01, t_end=2.0), rec)):
        up = P0.M_max - op.u["M2"]
        assert np.all(res.u_cmd == 0.08)
        np.testing.assert_allclose(res.u, up, rtol=1e-12)
        np.testing.assert_allclose(rec.told, up, rtol=1e-12)
        assert res.metrics["time_at_limit_pct"] == pytest.approx(100.0)
    rec = Recorder("Pw", "omega", cmd=0.05)          # a wind farm cannot produce more than it has
    res = om.simulate(op, S.step_Pm(0.01, t_end=1.0), rec)
    assert np.all(res.u == 0.0) and rec.told and max(rec.told) == 0.0
    rec = Recorder("Pw", "omega", cmd=-5.0, u_min=-10.0)   # nor curtail below zero
    res = om.simulate(op, S.step_Pm(0.01, t_end=1.0), rec)
    np.testing.assert_allclose(res.u, -op.u["Pw"])


def test_applied_input_never_leaves_its_range_with_a_lead_lag(heavy):
    op, lin = heavy
    ll = om.design_lead_lag(lin, "M2", "delta")
    res = om.simulate(op, S.paper_nonlinear_heavy(), ll)
    assert res.status == "ok"
    m2 = op.u["M2"] + res.u
    assert np.all(m2 <= P0.M_max + 1e-12) and np.all(m2 >= act.M_MIN)
    assert np.all(res.u >= ll.u_min) and np.all(res.u <= ll.u_max)
    assert np.max(res.u_cmd) > P0.M_max - op.u["M2"] + 0.01     # the clip did act
    assert 5.0 < res.metrics["time_at_limit_pct"] < 50.0
    assert res.metrics["peak_u"] <= P0.M_max - op.u["M2"] + 1e-12 or res.metrics["peak_u"] <= 0.1


def test_lead_lag_asymmetric_limits(light):
    op, lin = light
    ll = dataclasses.replace(om.design_lead_lag(lin, "M2", "delta"), u_min=-0.004, u_max=0.002)
    res = om.simulate_linear(lin, S.step_Pm(0.02, t_end=10.0), ll)
    assert np.min(res.u) == pytest.approx(-0.004) and np.max(res.u) == pytest.approx(0.002)
    with pytest.raises(ValueError, match="u_min"):
        dataclasses.replace(ll, u_min=0.01)


def test_anti_windup_leaves_the_limit_sooner_than_a_naive_clip(heavy):
    op, lin = heavy
    ll = om.design_lead_lag(lin, "M2", "delta")
    runs = {aw: om.simulate(op, S.paper_nonlinear_heavy(), dataclasses.replace(ll, anti_windup=aw))
            for aw in (True, False)}
    assert all(r.status == "ok" for r in runs.values())

    def last_at_limit(r):
        return r.t[np.abs(r.u_cmd - r.u) > 1e-12][-1]

    assert last_at_limit(runs[True]) < last_at_limit(runs[False]) - 1.0
    assert runs[True].metrics["time_at_limit_s"] < 0.8 * runs[False].metrics["time_at_limit_s"]
    assert runs[True].metrics["itae_omega"] < runs[False].metrics["itae_omega"]


def test_legacy_controller_without_applied_still_runs(light):
    op, _ = light

    class V1:
        input, output, Ts, u_max = "M2", "delta", 0.01, 0.001

        def reset(self):
            pass

        def step(self, y, omega):
            return -1.0

    res = om.simulate(op, S.step_Pm(0.01, t_end=1.0), V1())
    np.testing.assert_allclose(res.u, -0.001)        # symmetric limit from u_max


def test_the_removed_legacy_simulate_forms_raise_a_type_error_naming_the_new_call(light):
    """Issue 22: ``simulate(params, op, scenario, controller, options)`` is gone; every old
    form raises CallFormError (a TypeError) that names ``simulate(op, scenario, ...)``."""
    op, _ = light
    sc = S.step_Pm(0.01, t_end=1.0)
    new_call = r"simulate\(op, scenario, controller=None"
    for old in (lambda: om.simulate(P0, op, sc),                          # params first, 3 args
                lambda: om.simulate(P0, op, sc, None),                    # 4 positional
                lambda: om.simulate(P0, op, sc, None, op.options),        # 5 positional
                lambda: om.simulate(op, sc, options=op.options),          # options keyword
                lambda: om.simulate(op, sc, None, op.options)):           # options positional
        with pytest.raises(om.CallFormError, match=new_call) as err:
            old()
        assert isinstance(err.value, TypeError)
    with pytest.raises(TypeError, match="the old form with the params first was removed"):
        om.simulate(P0, op, sc)
    with pytest.raises(om.CallFormError, match="needs an OperatingPoint .* got Scenario"):
        om.simulate(sc, op)
    # the signature is the real one, not *args
    assert list(inspect.signature(om.simulate).parameters)[:3] == ["op", "scenario", "controller"]


# ---------------------------------------------------------------- optimised lead-lag

def _zmin_of(lin, ctrl):
    """ζ_min and eigenvalues (ln z / Ts, 1/s) of the sampled, delayed loop, built independently
    with python-control: the plant held by c2d(zoh), its output measured with the previous
    input (the feed-through one sample late, as the simulators measure), z^-n of delay, the
    controller's Tustin c2d, positive feedback."""
    import control

    i, j = lin.input_index(ctrl.input), lin.output_index(ctrl.output)
    n = lin.A.shape[0]
    P = control.c2d(control.ss(lin.A, lin.B[:, [i]], lin.C[[j], :], 0.0), ctrl.Ts, "zoh")
    hold = control.ss([[0.0]], [[1.0]], [[lin.D[j, i]]], 0.0, ctrl.Ts)      # d u(k-1)
    G = control.parallel(P, hold)
    H = control.c2d(control.ss(*ctrl.continuous_ss()), ctrl.Ts, "tustin")
    nd = round(ctrl.Td / ctrl.Ts)
    if nd:
        H = H * control.tf([1.0], [1.0] + [0.0] * nd, ctrl.Ts)
    z = control.feedback(G, H, sign=+1).poles().astype(complex)
    ev = (np.log(np.maximum(np.abs(z), 1e-300)) + 1j * np.angle(z)) / ctrl.Ts   # z = 0: ζ = 1
    assert G.nstates == n + 1
    return float(np.min(-ev.real / np.abs(ev))), ev


def test_closed_loop_evaluation_reproduces_the_issue_check(light, heavy):
    """K=+20, T1=0.1, T2=0.316 (a lag), Tw=10 on Vt->M2: ζ_min 0.257 light (issue 11).

    The issue quotes 0.170 at heavy; this model's HEAVY point gives 0.137 (both
    computed independently here with python-control's feedback)."""
    import control

    from owpp_model.controllers.lead_lag.controller import closed_loop_A

    ll = om.LeadLagController("M2", "Vt", 20.0, 10.0, 0.1, 0.316)
    for (_, lin), expect in ((light, 0.257), (heavy, 0.137)):
        ev = np.linalg.eigvals(closed_loop_A(lin, ll))      # the continuous idealisation
        z = float(np.min(-ev.real / np.abs(ev)))
        assert z == pytest.approx(expect, abs=5e-4)
        # the loop that runs (sampled at 10 ms, Vt fed back one sample late) is weaker,
        # far weaker at light (0.197 against 0.257)
        assert _zmin_of(lin, ll)[0] < z - (0.05 if lin is light[1] else 0.0)
        i, j = lin.input_index("M2"), lin.output_index("Vt")
        P = control.ss(lin.A, lin.B[:, [i]], lin.C[[j], :], lin.D[[j]][:, [i]])
        s = control.tf("s")
        H = 20 * 10 * s / (1 + 10 * s) * ((1 + 0.1 * s) / (1 + 0.316 * s)) ** 2
        p = control.feedback(P, H, sign=+1).poles()
        assert float(np.min(-p.real / np.abs(p))) == pytest.approx(z, abs=1e-6)


@pytest.mark.parametrize("point", ["light", "heavy"])
def test_optimiser_damps_vt_m2_and_reports_the_eigenvalues_zeta(point, request):
    from owpp_model.controllers.lead_lag.tuning import tune_lead_lag

    _, lin = request.getfixturevalue(point)
    c = tune_lead_lag(lin, "M2", "Vt", zeta=0.15)   # its time: benchmarks/bench_recompute.py
    z, ev = _zmin_of(lin, c)
    assert c.design["reached"] and z >= 0.15
    assert c.design["zeta_min"] == pytest.approx(z, abs=1e-8)
    big = np.abs(ev) < 1e3           # python-control's and ours agree on all but the dead-beat modes
    np.testing.assert_allclose(np.sort_complex(c.design["closed_loop_eigenvalues"][
        np.abs(c.design["closed_loop_eigenvalues"]) < 1e3]), np.sort_complex(ev[big]), atol=1e-6)
    assert c.design["peak_gain"] <= c.design["gain_max"] * (1 + 1e-9)
    assert 1 <= len(c.stage_list) <= 3
    # design_lead_lag hands over to the optimiser when the residue design misses
    d = om.design_lead_lag(lin, "M2", "Vt", zeta=0.15, Td=0.0)
    assert d.design["method"] == "optimised" and d.design["reached"]
    # with the default 20 ms of delay of a remote Vt it says honestly whether it reaches it
    d = om.design_lead_lag(lin, "M2", "Vt", zeta=0.15)
    assert d.Td == 0.02 and d.design["reached"] == (d.design["zeta_min"] >= 0.15)


def test_robust_design_covers_both_points(light, heavy):
    from owpp_model.controllers.lead_lag.tuning import tune_lead_lag

    c = tune_lead_lag([light[1], heavy[1]], "M2", "Vt", zeta=0.15)
    per = c.design["zeta_min_per_point"]
    for (_, lin), z in zip((light, heavy), per, strict=True):
        assert _zmin_of(lin, c)[0] == pytest.approx(z, abs=1e-8)
    assert c.design["zeta_min"] == min(per) >= 0.15


def test_gain_bound_is_respected_and_binds(light):
    from owpp_model.controllers.lead_lag.tuning import tune_lead_lag

    _, lin = light
    loose = tune_lead_lag(lin, "M2", "Vt", gain_max=25.0)
    tight = tune_lead_lag(lin, "M2", "Vt", gain_max=2.0)
    assert tight.design["peak_gain"] <= 2.0 * (1 + 1e-9)
    assert tight.design["zeta_min"] < loose.design["zeta_min"]
    with pytest.raises(ValueError, match="residue is zero"):
        tune_lead_lag(lin, "Qw", "delta")
    with pytest.raises(ValueError, match="at least one"):
        tune_lead_lag([], "M2", "Vt")


# ---------------------------------------------------------------- PSS

@pytest.mark.parametrize("signal", ["omega", "Pe"])
def test_pss_damps_the_heavy_paper_run_within_exciter_limits(heavy, signal):
    from owpp_model.controllers import PSSController, design_pss

    op, lin = heavy
    pss = design_pss(lin, signal)
    assert isinstance(pss, PSSController) and pss.input == "Upss" and pss.design["kind"] == "PSS"
    assert (pss.u_min, pss.u_max) == (act.UPSS_MIN, act.UPSS_MAX)
    assert pss.design["reached"] and _zmin_of(lin, pss)[0] >= 0.15 - 1e-9
    none = om.simulate(op, S.paper_nonlinear_heavy())
    res = om.simulate(op, S.paper_nonlinear_heavy(), pss)
    assert none.status == "pole_slip" and res.status == "ok"
    assert np.all(res.u >= act.UPSS_MIN - 1e-15) and np.all(res.u <= act.UPSS_MAX + 1e-15)
    assert res.metrics["zeta_em_cl"] == pytest.approx(pss.design["achieved_zeta"], abs=1e-9)


def test_pss_refuses_what_is_not_a_pss(light):
    from owpp_model.controllers import PSSController, design_pss

    _, lin = light
    with pytest.raises(ValueError, match="acts on Upss"):
        PSSController("M2", "omega", 1.0, 10.0, 0.1, 0.1)
    with pytest.raises(ValueError, match="measures one of"):
        design_pss(lin, "Vt")


# ---------------------------------------------------------------- metrics a person can read

def test_settling_time_is_finite_for_a_run_that_plainly_settles():
    from owpp_model.simulation.metrics import metric_notes, response_metrics, settling_time

    t = np.linspace(0, 20, 2001)
    zeta, wn = 0.05, 2.4                      # decays to 9 % of its start by the end, not to 2 %
    x = np.exp(-zeta * wn * t) * np.sin(wn * math.sqrt(1 - zeta**2) * t)
    ts, note = settling_time(t, 1.0 + 0.1 * x)
    assert math.isfinite(ts) and "extrapolated" in note
    # the envelope of the peaks, not of the signal's start, fixes the estimate: within 10 %
    assert ts == pytest.approx(-math.log(0.02 * 0.96) / (zeta * wn), rel=0.1)
    grow = np.exp(+0.05 * t) * np.sin(2.4 * t)
    assert math.isinf(settling_time(t, 1.0 + 0.1 * grow)[0])
    m = response_metrics(t, 1.0 + 0.1 * x, 1e-3 * x, None)
    notes = metric_notes(t, 1.0 + 0.1 * x, m)
    assert math.isnan(m["overshoot_pct"]) and "no net change" in notes["overshoot_pct"]


def test_growing_linear_run_is_unstable_and_damped_one_ok(light):
    _, lin = light
    sc = S.step_Pm(0.01, t_end=20.0)
    assert om.simulate_linear(lin, sc).status == "unstable"   # open-loop EM mode Re = +0.28 1/s
    ll = om.design_lead_lag(lin, "M2", "delta")
    res = om.simulate_linear(lin, sc, ll)
    assert res.status == "ok"
    m = res.metrics
    assert m["zeta_em_cl"] == pytest.approx(0.15, abs=1e-6)
    assert m["zeta_est"] == pytest.approx(m["zeta_em_cl"], abs=0.03)   # response beside eigenvalues
    assert math.isfinite(m["settling_time_s"])


def test_a_run_shorter_than_two_swings_is_not_called_unstable(light):
    """2 s of a 2.5 s swing: the lead-lag's decaying |Δω| peaked late in the run (1.29e-3 in
    its first half, 0.97e-3 in its second) and the quarters' comparison said "unstable"."""
    from owpp_model.simulation.metrics import growing

    _, lin = light
    ll = om.design_lead_lag(lin, "M2", "delta")
    res = om.simulate_linear(lin, S.step_Pm(0.01, t_end=2.0), ll)
    assert res.status == "ok"
    t = np.linspace(0.0, 2.0, 201)
    assert not growing(t, np.exp(-0.3 * t) * np.sin(2.48 * t))     # decaying, under one cycle
    assert growing(t, 1e-3 * np.expm1(0.5 * t))                       # a real mode growing
    t = np.linspace(0.0, 20.0, 2001)
    assert growing(t, np.exp(0.05 * t) * np.sin(2.48 * t))            # eight cycles, growing
    assert not growing(t, np.exp(-0.05 * t) * np.sin(2.48 * t))


def test_metric_labels_cover_every_metric_and_mark_the_best(light):
    from owpp_model.simulation.metrics import METRIC_LABELS, best_runs

    op, lin = light
    sc = S.paper_linear()
    runs = {"none": om.simulate(op, sc), "lead-lag": om.simulate(op, sc, om.design_lead_lag(lin))}
    vector_only = {"time_at_modulation_limit_s", "peak_chopper"}     # the VSC's fault limits
    assert set(runs["lead-lag"].metrics) == set(METRIC_LABELS) - vector_only
    assert all(better in ("lower", "higher") and unit for _, unit, better in METRIC_LABELS.values())
    best = best_runs({k: r.metrics for k, r in runs.items()})
    assert best["itae_omega"] == "lead-lag" and best["zeta_em_cl"] == "lead-lag"
    assert best["peak_u"] == "none"                            # no controller, no effort


@pytest.mark.parametrize("out", ["delta", "Vt"])
def test_every_acting_pair_gets_its_best_achievable_damping(light, out):
    """The optimiser never reports less than its own screen, nor other than the eigenvalues say."""
    from owpp_model.controllers.lead_lag.tuning import screen_lead_lag, tune_lead_lag

    _, lin = light
    for inp in ("M2", "delta2", "Pw", "Upss"):
        lo, hi = (act.UPSS_MIN, act.UPSS_MAX) if inp == "Upss" else (-0.1, 0.1)
        c = tune_lead_lag(lin, inp, out, u_min=lo, u_max=hi)
        z, _ = _zmin_of(lin, c)
        assert c.design["zeta_min"] == pytest.approx(z, abs=1e-8)
        assert z >= screen_lead_lag(lin, inp, out, u_min=lo, u_max=hi) - 1e-12
        assert (c.u_min, c.u_max) == (lo, hi)


def test_drive_runs_one_v2_sample_outside_the_simulator(light):
    from owpp_model.simulation.result import drive

    _, lin = light
    ll = om.design_lead_lag(lin, "M2", "delta")
    naive = dataclasses.replace(ll, anti_windup=False)
    for c in (ll, naive):
        c.reset()
    cmd, u = drive(ll, 5.0, 0.0, hi=0.02)
    cmd_n, u_n = drive(naive, 5.0, 0.0, hi=0.02)
    assert cmd == cmd_n and abs(cmd) > 0.1
    assert u == u_n == (0.02 if cmd > 0 else ll.u_min)
    # the anti-windup moved the washout state; the naive one did not
    assert drive(ll, 5.0, 0.0)[0] != drive(naive, 5.0, 0.0)[0]


def test_converter_inputs_are_not_actuators_without_the_hvdc_link():
    from owpp_model.model.actuators import UnknownActuatorError, headroom

    op = om.solve_operating_point(P0, om.LIGHT, om.ModelOptions(hvdc=False))
    for name in ("M2", "delta2", "Pw"):
        with pytest.raises(UnknownActuatorError, match="HVDC link is off"):
            headroom(op, name)
    assert headroom(op, "Upss") == (pytest.approx(0.05), pytest.approx(0.1))


def test_the_smib_without_the_hvdc_link_simulates_with_a_pss():
    op = om.solve_operating_point(P0, om.LIGHT, om.ModelOptions(hvdc=False))
    res = om.simulate(op, S.step_Pm(0.01, t_end=2.0), om.design_pss(om.linearize(op), "omega"))
    assert res.status == "ok" and np.all(np.isfinite(res.y["delta"]))


def test_a_real_em_mode_gets_a_named_error_from_every_design() -> None:
    """With D = 300 pu the EM mode is overdamped (real): the designs, which compensate phase
    at the mode's frequency, raise NonOscillatoryModeError, not ZeroDivisionError (issue 13)."""
    p = dataclasses.replace(om.SystemParams(), D=300.0)
    op = om.solve_operating_point(p, om.OperatingConditions(P=0.4, Vt=1.0, Pw=0.9, Qw=0.1),
                                  om.ModelOptions())
    lin = om.linearize(op)
    em = om.modal_analysis(lin).em
    assert em.imag == 0.0 and em.real < 0          # the premise: a real, stable EM mode
    designs = (lambda: om.design_lead_lag(lin, input="M2", output="delta", zeta=0.15),
               lambda: om.design_pss(lin, "omega", 0.15),
               lambda: om.tune_lead_lag(lin, input="M2", output="delta", zeta=0.15),
               lambda: om.best_pair(op, om.scenarios.paper_nonlinear_heavy()))
    for design in designs:
        with pytest.raises(om.NonOscillatoryModeError, match="not oscillatory.*smaller D"):
            design()
