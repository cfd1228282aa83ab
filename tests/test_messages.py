"""Errors on the page are sentences for a person; the exception goes to the log."""

from __future__ import annotations

import dataclasses
import logging
import re

import pytest

import owpp_model as om
from owpp_dash.content import messages as msg
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr


def test_ka_zero_is_manual_excitation_not_an_error() -> None:
    r = pa.analyse(pa.DashInputs(KA=0.0))
    assert isinstance(r, pa.Analysis) and r.op.u["Efd_ref"] == r.op.x["Efd"]
    assert "manual excitation" in r.inputs.describe()


def test_with_ka_zero_the_field_voltage_rests_at_its_setpoint_whatever_vref() -> None:
    """TA dEfd/dt = Efd_ref + KA (Vref − Vt + Upss) − Efd: with KA = 0 only Efd_ref counts."""
    p0 = dataclasses.replace(om.SystemParams(), KA=0.0)
    op = om.solve_operating_point(p0, om.LIGHT)
    i = om.STATES.index("Efd")
    for vref in (0.0, 1.0, 10.0, 1e3):
        u = dict(op.u, Vref=vref)
        f = om.derivatives(tuple(op.x0), tuple(u[k] for k in om.INPUTS), p0, op.options)
        assert f[i] == 0.0
        u["Efd_ref"] += 0.1
        f = om.derivatives(tuple(op.x0), tuple(u[k] for k in om.INPUTS), p0, op.options)
        assert f[i] == pytest.approx(0.1 / p0.TA, rel=1e-12)


@pytest.mark.parametrize("make", [
    lambda: dataclasses.replace(om.SystemParams(), KA=-1.0),
    lambda: dataclasses.replace(om.SystemParams(), TA=0.0),
    lambda: om.ModelOptions(Efd_min=3.0, Efd_max=2.0),
    lambda: om.solve_operating_point(om.SystemParams(), om.LIGHT, om.ModelOptions(Efd_max=1.0)),
])
def test_a_bad_exciter_setting_is_a_sentence_naming_its_limit(make) -> None:
    with pytest.raises(om.model.param_checks.ExciterSettingError) as err:
        make()
    shown = msg.user_message(err.value)
    assert msg.is_for_a_person(shown) and "failed unexpectedly" not in shown
    assert re.search(r"\d", shown)                       # it names the limit


def test_a_fault_on_the_linear_model_is_a_sentence_with_the_way_out() -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    dist = pr.DisturbanceSpec(preset="fault", model="linear")
    with pytest.raises(ValueError) as err:
        pr.run_simulation(a, dist, None)
    assert "simulate_linear" in str(err.value)              # the model's own words ...
    shown = msg.user_message(err.value, action="The simulation")
    assert shown == msg.LINEAR_FAULT                        # ... are not what the page says
    assert "nonlinear model in the Disturbance tab" in shown


def test_known_model_messages_are_rewritten_or_passed_as_they_are() -> None:
    r = pa.analyse(pa.DashInputs(X3=0.0))
    assert isinstance(r, pa.Infeasible) and r.message == (
        "X3 = 0.0 is outside its physical range, 0.0001 to 10; choose a value in it.")
    r = pa.analyse(pa.DashInputs(P=1.5, Pw=1.6))
    assert isinstance(r, pa.Infeasible) and "exceeds what the line X3 can carry" in r.message
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    with pytest.raises(ValueError) as err:
        pr.make_controller(pr.ControllerSpec(kind="lead-lag", input="M1", output="delta"), a)
    shown = msg.user_message(err.value)
    assert shown.startswith("The pair M1 → δ cannot damp the EM mode: its residue is zero")
    assert msg.is_for_a_person(shown)


def test_an_unexpected_exception_is_a_generic_sentence_and_a_logged_traceback(
        caplog: pytest.LogCaptureFixture) -> None:
    try:
        raise RuntimeError("index 7 out of range in pbh_measures()")
    except RuntimeError as exc:
        with caplog.at_level(logging.DEBUG, logger="owpp_dash.content.messages"):
            shown = msg.user_message(exc, action="The analysis")
    assert shown == "The analysis failed unexpectedly; the details are in the server log."
    rec = [r for r in caplog.records if r.levelno == logging.ERROR]
    assert rec and rec[0].exc_info is not None and "pbh_measures()" in rec[0].getMessage()


def test_a_value_error_too_technical_to_show_becomes_generic(
        caplog: pytest.LogCaptureFixture) -> None:
    exc = ValueError("LeadLagController.T1 must be a finite number > 0, got nan")
    with caplog.at_level(logging.WARNING, logger="owpp_dash.content.messages"):
        shown = msg.user_message(exc, action="The design")
    assert shown == "The design failed unexpectedly; the details are in the server log."
    assert any("LeadLagController" in r.getMessage() for r in caplog.records)
    assert msg.person_text("loss of synchronism: |delta| passed 180 deg at t = 8.800 s") \
        .startswith("loss of synchronism")
    assert "server log" in msg.person_text("Traceback (most recent call last): ...")


@pytest.mark.parametrize("text", [
    "ValueError: x", "internal check failed: |dx/dt| = 72", "use simulate_linear",
    "SystemParams.X3 must be > 0", "call simulate() first", 'File "/x.py", line 3',
    "pbh_measures(lin, mode) failed", "owpp_model.sweep says no", "math domain error",
])
def test_what_the_page_never_shows(text: str) -> None:
    assert not msg.is_for_a_person(text)


@pytest.mark.parametrize("text", [msg.LINEAR_FAULT, msg.UNBALANCED,
                                  "SG power P = 0.6 pu cannot pass the transformer Xt: P must "
                                  "stay below Vt*Vm/Xt = 5.56 pu",
                                  "inverter modulation index M2 = 1.155 is outside (0, M_max = "
                                  "1.1547] (it needs an AC voltage of 1.155 pu from Vdc = 2 pu)"])
def test_sentences_for_a_person_pass(text: str) -> None:
    assert msg.is_for_a_person(text)


def test_a_ka_as_small_as_a_float_can_be_is_as_good_as_manual_excitation() -> None:
    r = pa.analyse(pa.DashInputs(KA=5e-324))           # accepted by the box (KA ≥ 0)
    m = pa.analyse(pa.DashInputs(KA=0.0))
    assert isinstance(r, pa.Analysis) and isinstance(m, pa.Analysis)
    assert r.em == pytest.approx(m.em, abs=1e-12)


@pytest.mark.parametrize("spec,words", [
    (pr.DisturbanceSpec(preset="custom", fault_t=25.0, t_end=20.0),
     "The fault at 25.0 s is not before the end of the run (20.0 s)"),
    (pr.DisturbanceSpec(preset="custom", fault_t=19.9, fault_cycles=50, t_end=20.0),
     "The fault at 19.9 s lasting 50.0 cycles clears only after the end of the run (20.0 s)"),
    (pr.DisturbanceSpec(preset="custom", fault_location="none", t_end=0.001),
     "The simulated time must be at least the integration step of 0.01 s."),
])
def test_a_custom_disturbance_that_does_not_fit_the_run_says_what_to_change(
        spec: pr.DisturbanceSpec, words: str) -> None:
    with pytest.raises(ValueError) as err:
        pr.make_scenario(spec).check_faults(50.0)
    assert not msg.is_for_a_person(str(err.value))        # the model's words name t_end
    shown = msg.user_message(err.value, action="The disturbance")
    assert words in shown and msg.is_for_a_person(shown)

