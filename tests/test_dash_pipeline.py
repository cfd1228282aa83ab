"""The dashboard's pipeline: control values -> owpp_model results, nothing invented."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.scene import SceneState
from owpp_model.analysis.selection import pbh_measures


def test_analysis_equals_the_model_called_directly() -> None:
    inp = pa.DashInputs(Pw=0.7, Qw=0.2, P=0.5, Vt=1.02)
    a = pa.analyse(inp)
    assert isinstance(a, pa.Analysis)
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.OperatingConditions(P=0.5, Vt=1.02, Pw=0.7, Qw=0.2),
                                  om.ModelOptions())
    lin = om.linearize(op)
    modes = om.modal_analysis(lin)
    m = pbh_measures(lin, modes.em, modes)
    np.testing.assert_allclose(a.lin.A, lin.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a.modes.eigenvalues, modes.eigenvalues, rtol=1e-12)
    np.testing.assert_allclose(a.measures.controllability, m.controllability, rtol=1e-10,
                               atol=1e-16)
    np.testing.assert_allclose(a.measures.observability, m.observability, rtol=1e-10)


def test_parameters_and_options_reach_the_model() -> None:
    base = pa.analyse(pa.DashInputs())
    lowka = pa.analyse(pa.DashInputs(KA=20.0, D=2.0))
    assert isinstance(base, pa.Analysis) and isinstance(lowka, pa.Analysis)
    assert lowka.params.KA == 20.0 and lowka.params.D == 2.0
    # A lower exciter gain and some damping move the EM mode to the left.
    assert lowka.em.real < base.em.real
    nohvdc = pa.analyse(pa.DashInputs(hvdc=False))
    assert isinstance(nohvdc, pa.Analysis)
    assert "Vdc" not in nohvdc.lin.states
    assert set(nohvdc.measures.inputs) == {"Upss"}


def test_infeasible_operating_point_names_the_limit() -> None:
    r = pa.analyse(pa.DashInputs(Pw=1.6, P=1.5))
    assert isinstance(r, pa.Infeasible)
    assert r.stage == "operating point"
    assert "limit" in r.message or "outside" in r.message
    assert "Infeasible" in r.text()


@pytest.mark.parametrize("field,value", [("X3", 0.0), ("X3", -1.0), ("KA", -5.0),
                                         ("D", -1.0), ("KA", float("nan"))])
def test_invalid_parameters_are_infeasible_not_errors(field: str, value: float) -> None:
    r = pa.analyse(dataclasses.replace(pa.DashInputs(), **{field: value}))
    assert isinstance(r, pa.Infeasible)
    assert r.stage == "parameters"
    assert field in r.message


def test_non_finite_condition_is_infeasible() -> None:
    r = pa.analyse(pa.DashInputs(Pw=float("nan")))
    assert isinstance(r, pa.Infeasible)


def test_warm_start_is_kept_only_for_feasible_points() -> None:
    w = pa.WarmStart()
    a = pa.analyse(pa.DashInputs(), w)
    assert isinstance(a, pa.Analysis) and w.op is a.op
    bad = pa.analyse(pa.DashInputs(Pw=1.6, P=1.5), w)
    assert isinstance(bad, pa.Infeasible)
    assert w.op is a.op
    # unity_pf uses the warm start (a Newton iteration); results agree with a cold start.
    uw = pa.analyse(pa.DashInputs(inverter_target="unity_pf"), w)
    uc = pa.analyse(pa.DashInputs(inverter_target="unity_pf"))
    assert isinstance(uw, pa.Analysis) and isinstance(uc, pa.Analysis)
    np.testing.assert_allclose(uw.modes.eigenvalues, uc.modes.eigenvalues, rtol=1e-9)


def test_bar_values_kinds() -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    ins, cv, outs, ov, _, _ = pa.bar_values(a, "paper", pair_input="M2", pair_output="delta")
    np.testing.assert_array_equal(cv, a.measures.controllability)
    np.testing.assert_array_equal(ov, a.measures.observability)
    _, cg, _, og, _, _ = pa.bar_values(a, "geometric", pair_input="M2", pair_output="delta")
    assert np.all((cg >= 0) & (cg <= 1 + 1e-12)) and np.all((og >= 0) & (og <= 1 + 1e-12))
    _, rc, _, ro, t1, t2 = pa.bar_values(a, "residue", pair_input="M2", pair_output="delta")
    j, i = outs.index("delta"), ins.index("M2")
    np.testing.assert_allclose(rc, np.abs(a.measures.residues[j, :]))
    np.testing.assert_allclose(ro, np.abs(a.measures.residues[:, i]))
    assert "delta" in t1 and "M2" in t2
    with pytest.raises(ValueError, match="unknown measure kind"):
        pa.bar_values(a, "bogus", pair_input="M2", pair_output="delta")  # type: ignore[arg-type]


def test_every_controller_kind_is_built_by_owpp_model_for_its_pair() -> None:
    import owpp_model as om

    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    assert pr.CONTROLLER_KINDS == ("none", "PSS", "lead-lag", "neural")
    pss = pr.make_controller(pr.ControllerSpec(kind="PSS", input="Upss", output="Pe"), a)
    want = om.design_pss(a.lin, "Pe", 0.15)
    assert isinstance(pss, om.PSSController) and pss.K == want.K
    assert (pss.u_min, pss.u_max) == (om.actuators.UPSS_MIN, om.actuators.UPSS_MAX)
    res = pr.make_controller(pr.ControllerSpec(kind="lead-lag", input="M2", output="Vt"), a)
    assert res.K == om.design_lead_lag(a.lin, "M2", "Vt", 0.15).K
    opt = pr.make_controller(pr.ControllerSpec(kind="lead-lag", input="M2", output="Vt",
                                               design="optimised"), a)
    tuned = om.tune_lead_lag([a.lin], "M2", "Vt", zeta=0.15)
    assert opt.K == tuned.K and opt.stage_list == tuned.stage_list
    assert pr.ControllerSpec(kind="lead-lag", design="optimised").label() == "lead-lag opt. M2 → δ"
    assert pr.ControllerSpec(kind="PSS", input="Upss", output="omega").label() == "PSS Upss → Δω"
    with pytest.raises(ValueError, match="a PSS acts on Upss"):
        pr.make_controller(pr.ControllerSpec(kind="PSS", input="M2", output="delta"), a)
    with pytest.raises(ValueError, match="unknown lead-lag design"):
        pr.make_controller(pr.ControllerSpec(kind="lead-lag", design="bogus"), a)


def test_sweep_matches_point_by_point_analysis() -> None:
    inp = pa.DashInputs()
    x = np.linspace(0.2, 1.5, 9)
    sw = pa.sweep(inp, "Pw", x)
    assert sw["x"].shape == (9,)
    assert sw["feasible"].any() and not sw["feasible"].all()
    for k, v in enumerate(x):
        r = pa.analyse(dataclasses.replace(inp, Pw=float(v)))
        assert isinstance(r, pa.Analysis) == bool(sw["feasible"][k])
        if isinstance(r, pa.Analysis):
            np.testing.assert_allclose(sw["em"][k], r.em, rtol=1e-8)
            np.testing.assert_allclose(sw["controllability"]["M2"][k],
                                       r.measures.controllability[r.measures.inputs.index("M2")],
                                       rtol=1e-6)
        else:
            assert sw["reasons"][k]
    with pytest.raises(ValueError):
        pa.sweep(inp, "KA", x)


def test_scenarios_from_the_disturbance_controls() -> None:
    sc = pr.make_scenario(pr.DisturbanceSpec())
    assert sc.name == "paper_nonlinear_heavy"
    c = pr.make_scenario(pr.DisturbanceSpec(preset="custom", dPm=0.1, fault_location="pcc",
                                            fault_t=2.0, fault_cycles=5, t_end=8.0))
    assert c.t_end == 8.0 and len(c.events) == 2
    with pytest.raises(ValueError, match="empty"):
        pr.make_scenario(pr.DisturbanceSpec(preset="custom", dPm=0.0, fault_location="none"))
    with pytest.raises(ValueError):
        pr.make_scenario(pr.DisturbanceSpec(preset="custom", fault_cycles=-1))
    with pytest.raises(ValueError, match="unknown disturbance"):
        pr.make_scenario(pr.DisturbanceSpec(preset="nope"))


def test_controllers_from_the_controller_controls() -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    assert pr.make_controller(pr.ControllerSpec(kind="none"), a) is None
    ll = pr.make_controller(pr.ControllerSpec(kind="lead-lag", input="M2", output="delta"), a)
    assert ll.input == "M2" and ll.output == "delta"
    with pytest.raises(ValueError):
        # The rectifier index cannot act on the mode: a clear refusal.
        pr.make_controller(pr.ControllerSpec(kind="lead-lag", input="M1", output="delta"), a)
    with pytest.raises(ValueError, match="does not exist"):
        pr.make_controller(pr.ControllerSpec(kind="lead-lag", input="Pm", output="delta"), a)
    with pytest.raises(ValueError, match="unknown controller"):
        pr.make_controller(pr.ControllerSpec(kind="fuzzy"), a)


def test_linear_simulation_of_a_fault_is_refused_clearly() -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    with pytest.raises(ValueError, match="fault"):
        pr.run_simulation(a, pr.DisturbanceSpec(model="linear"), None)


def test_simulation_streams_and_reaches_the_end() -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    ctrl = pr.make_controller(pr.ControllerSpec(kind="lead-lag"), a)
    calls: list[float] = []
    res = pr.run_simulation(a, pr.DisturbanceSpec(), ctrl,
                            progress=lambda f, t, y: calls.append(f))
    assert res.status == "ok", res.message
    assert len(calls) > 5 and calls[-1] == 1.0
    assert res.t[-1] == pytest.approx(20.0)
    assert "itae_omega" in res.metrics


def test_scene_state_from_an_analysis_is_valid() -> None:
    for hvdc in (True, False):
        a = pa.analyse(pa.DashInputs(hvdc=hvdc))
        assert isinstance(a, pa.Analysis)
        s = SceneState(**pr.scene_state_kwargs(a))
        assert s.hvdc == hvdc
        assert s.delta == pytest.approx(a.op.x["delta"])


def test_scene_run_arrays_name_the_faulted_bus() -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    dist = pr.DisturbanceSpec()
    ctrl = pr.make_controller(pr.ControllerSpec(kind="lead-lag"), a)
    res = pr.run_simulation(a, dist, ctrl)
    rec = pr.RunRecord(pr.ControllerSpec(kind="lead-lag"), res.t, res.y, res.status,
                       res.message, res.metrics, {})
    arr = pr.scene_run_arrays(a, dist, rec)
    on = res.y["fault"] > 0.5
    assert on.any()
    assert {arr["fault"][k] for k in np.flatnonzero(on)} == {"infinite_bus"}
    assert all(arr["fault"][k] is None for k in np.flatnonzero(~on))
    assert np.all(arr["VB"][on] == 0.0) and np.all(arr["VB"][~on] == a.params.VB)


def test_scene_run_arrays_light_the_equipment_whose_limit_acts() -> None:
    """The M2 lead-lag's command clipped at the light point lights the inverter exactly where
    u differs from u_cmd; with the exciter ceiling on, Efd at its limit lights the generator;
    the diagram's SceneState carries both into the glow and the label."""
    from owpp_dash.scene.diagram import label_texts, node_colors
    from owpp_dash.scene.state import COLOR_LIMIT, Run

    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    dist = pr.DisturbanceSpec()
    spec = pr.ControllerSpec(kind="lead-lag")
    res = pr.run_simulation(a, dist, pr.make_controller(spec, a))
    rec = pr.RunRecord(spec, res.t, res.y, res.status, res.message, res.metrics, {})
    arr = pr.scene_run_arrays(a, dist, rec)
    clipped = np.abs(res.y["u"] - res.y["u_cmd"]) > 1e-9
    assert clipped.any() and not clipped.all()
    np.testing.assert_array_equal(arr["limit_inverter"] > 0.5, clipped)
    assert "limit_generator" not in arr                       # no ceiling, no PSS
    k = int(np.flatnonzero(clipped)[0])
    run = Run(res.t, arr)
    s_on, s_off = run.at(float(res.t[k])), run.at(0.0)
    assert node_colors(s_on)["inverter"] == COLOR_LIMIT != node_colors(s_off)["inverter"]
    assert "at its limit" in label_texts(s_on)["label_inverter"]
    assert "limit" not in label_texts(s_off)["label_inverter"]
    ceiling = pa.analyse(pa.DashInputs(exciter_ceiling=True))
    assert isinstance(ceiling, pa.Analysis)
    fault = pr.DisturbanceSpec(preset="custom", fault_location="pcc", fault_t=1.0, fault_cycles=5.0)
    res2 = pr.run_simulation(ceiling, fault, None)
    rec2 = pr.RunRecord(pr.ControllerSpec(), res2.t, res2.y, res2.status, res2.message,
                        res2.metrics, {})
    arr2 = pr.scene_run_arrays(ceiling, fault, rec2)
    at = np.asarray(res2.y["Efd_limit"]) != 0
    assert at.any()
    np.testing.assert_array_equal(arr2["limit_generator"] > 0.5, at)
    s_lim = Run(res2.t, arr2).at(float(res2.t[int(np.flatnonzero(at)[0])]))
    assert node_colors(s_lim)["sg_stator"] == COLOR_LIMIT
    assert "exciter at its limit" in label_texts(s_lim)["label_sg"]


def test_a_set_cancel_event_stops_the_simulation() -> None:
    import threading

    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    cancel = threading.Event()
    seen: list[float] = []

    def progress(frac: float, t: np.ndarray, y: dict) -> None:
        seen.append(frac)
        if frac > 0.1:
            cancel.set()

    res = pr.run_simulation(a, pr.DisturbanceSpec(), None, progress=progress, cancel=cancel)
    assert res.status == "cancelled"
    assert res.t[-1] < 0.5 * 20.0


def test_neural_controller_is_pretrained_and_each_run_gets_a_fresh_copy() -> None:
    import owpp_model as om

    h = om.HEAVY
    a = pa.analyse(pa.DashInputs(Pw=h.Pw, Qw=h.Qw, P=h.P, Vt=h.Vt))
    assert isinstance(a, pa.Analysis)
    c1 = pr.make_controller(pr.ControllerSpec(kind="neural"), a)
    c2 = pr.make_controller(pr.ControllerSpec(kind="neural"), a)
    assert c1 is not c2
    # the pair's default measurement delay (20 ms: δ is measured away from M2), also on the
    # copy kept in memory
    from owpp_model.controllers.sampled_loop import default_delay

    assert c1.Td == c2.Td == default_delay(c1.input, c1.output) == 0.02
    s1, s2 = c1.state_dict(), c2.state_dict()
    for name in ("identifier", "controller"):
        for k, v in s1[name].items():
            np.testing.assert_array_equal(np.asarray(v), np.asarray(s2[name][k]))
    r1 = pr.run_simulation(a, pr.DisturbanceSpec(), c1)
    # c1 learned online during its run; a controller made afterwards must still
    # start from the pre-trained weights (the cache is not mutated by a run).
    c3 = pr.make_controller(pr.ControllerSpec(kind="neural"), a)
    r3 = pr.run_simulation(a, pr.DisturbanceSpec(), c3)
    r2 = pr.run_simulation(a, pr.DisturbanceSpec(), c2)
    np.testing.assert_array_equal(r1.y["delta"], r3.y["delta"])
    np.testing.assert_array_equal(r1.y["delta"], r2.y["delta"])
    assert c1.history["t"].size > 100


def test_headroom_text_is_empty_for_an_actuator_the_model_does_not_have() -> None:
    from owpp_dash.views import control_view as cv

    a = pa.analyse(pa.DashInputs(hvdc=False))
    assert isinstance(a, pa.Analysis) and "delta2" not in a.lin.inputs
    assert cv.headroom_text(a, pr.ControllerSpec(kind="lead-lag", input="delta2")) == ""
    assert "Headroom of Upss" in cv.headroom_text(a, pr.ControllerSpec(kind="PSS", input="Upss",
                                                                        output="omega"))
