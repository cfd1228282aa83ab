"""Every guided lesson's statements and answers, checked on the model.

The answers are computed by the lessons' own functions; these tests compute
them again another way (``owpp_model`` directly, or an independent physical
argument) and check every claim the texts make. Numbers are read out of the
lesson texts (``owpp_dash/content/lessons.py``), so a text edited to say something
else fails until the model agrees; a number a test does not check fails too.
"""

from __future__ import annotations

import importlib.util
import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.content import lessons as ls
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views import lesson_view as lv
from owpp_dash.views import panel as views

P0 = om.SystemParams()
W0 = 2 * math.pi * P0.f0
_NUM = re.compile(r"(?<![\w.])[-−]?\d+(?:\.\d+)?(?!\w)")


def _text(les: ls.Lesson) -> str:
    parts = [les.title, *les.steps]
    for q in les.questions:
        parts += [q.text, q.why, *q.choices]
    return " ".join(" ".join(parts).split()).replace("−", "-")


def _find(pattern: str, les: ls.Lesson) -> tuple[str, ...]:
    m = re.search(pattern, _text(les))
    assert m is not None, f"lesson {les.key!r} no longer says {pattern!r}"
    return m.groups()


def _title_number(les: ls.Lesson) -> str:
    return les.title.split(".")[0]


CHECKED = {
    "zero": set(),
    "pw": {"0", "0.9"},
    "units": {"2", "180", "1", "50"},
    "itae": {"7", "10"},
    "limit": {"0.1", "2", "3", "1"},
}
"""The numbers each lesson's text may contain: each is checked by that lesson's test below."""


def _analysis(inputs: pa.DashInputs) -> pa.Analysis:
    a = pa.analyse(inputs)
    assert isinstance(a, pa.Analysis), a
    return a


def _zeta(cond: om.OperatingConditions) -> float:
    lam = om.modal_analysis(om.linearize(om.solve_operating_point(P0, cond))).em
    return -lam.real / abs(lam)


# ------------------------------------------------------------------ structure
def test_five_lessons_each_one_setup_a_few_steps_and_checkable_questions() -> None:
    assert len(ls.LESSONS) >= 5
    assert len({les.key for les in ls.LESSONS}) == len(ls.LESSONS)
    for n, les in enumerate(ls.LESSONS, start=1):
        assert _title_number(les) == str(n)
        assert 2 <= len(les.steps) <= 4 and les.questions, les.key
        a = _analysis(les.setup.inputs())                     # the setup is feasible
        assert a.inputs == les.setup.inputs()
        for q in les.questions:
            e = q.answer(les.setup)
            if q.kind == "choice":
                assert e in q.choices and len(q.choices) >= 2, (les.key, q.text)
                assert ls.check_answer(q, les.setup, str(e)).correct
                wrong = next(c for c in q.choices if c != e)
                assert not ls.check_answer(q, les.setup, wrong).correct
            else:
                assert math.isfinite(e)
                tol = q.tol or 0.02 * abs(e)
                assert ls.check_answer(q, les.setup, f"{e:.6g}").correct
                assert ls.check_answer(q, les.setup, str(e + tol * 1.01)).correct is False
                assert ls.check_answer(q, les.setup, str(e - tol * 0.9).replace("-", "−")).correct


def test_every_number_in_a_lesson_text_is_one_its_test_checks() -> None:
    assert set(CHECKED) == {les.key for les in ls.LESSONS}
    for les in ls.LESSONS:
        body = _text(les)[len(les.title):]
        found = set(_NUM.findall(body))
        assert found <= CHECKED[les.key], (les.key, found - CHECKED[les.key])


def test_bad_answers_are_refused_with_a_sentence() -> None:
    les = ls.lesson("pw")
    with pytest.raises(ls.LessonError, match="not a number"):
        ls.check_answer(les.questions[0], les.setup, "1,2")
    with pytest.raises(ls.LessonError, match="not one of the choices"):
        ls.check_answer(les.questions[2], les.setup, "maybe")
    with pytest.raises(ls.LessonError, match="no lesson"):
        ls.lesson("nope")


# -------------------------------------------------------------------- claims
def _zero_cols(wind: str) -> set[str]:
    a = _analysis(pa.DashInputs(wind_model=wind))
    R = np.abs(a.measures.residues)
    return {n for i, n in enumerate(a.measures.inputs) if R[:, i].max() <= 1e-9 * R.max()}


def test_lesson_zero_power_into_the_dc_link_is_pw_and_what_the_wind_model_changes() -> None:
    les = ls.lesson("zero")
    assert "the power entering the DC link is exactly Pw whatever the rectifier side" in _text(les)
    assert _zero_cols("constant_power") == {"M1", "delta1", "Qw"}
    assert _zero_cols("constant_impedance") == {"delta1"}
    # the physical reason: the HVDC power does not respond to M1, δ1, Qw at all
    a = _analysis(les.setup.inputs())
    m = a.measures
    R_phvdc = np.abs(m.residues[m.outputs.index("Phvdc")])
    for name in ("M1", "delta1", "Qw"):
        assert R_phvdc[m.inputs.index(name)] <= 1e-9 * R_phvdc.max(), name
    assert les.questions[0].answer(les.setup) == "M1, δ1 and Qw"
    assert les.questions[1].answer(les.setup) == "δ1 only"


def test_lesson_pw_the_em_mode_loses_damping_as_pw_rises() -> None:
    les = ls.lesson("pw")
    lo, hi = _find(r"Note ζ at Pw = ([\d.]+), then move the Pw slider to ([\d.]+) \(the light", les)
    assert float(hi) == om.LIGHT.Pw and les.setup.sliders()["Pw"] == float(lo)
    zs = [_zeta(om.OperatingConditions(P=om.LIGHT.P, Vt=om.LIGHT.Vt, Pw=pw, Qw=om.LIGHT.Qw))
          for pw in np.linspace(float(lo), float(hi), 7)]
    assert np.all(np.diff(zs) < 0)                              # less damped all the way
    assert les.questions[0].answer(les.setup) == pytest.approx(100 * zs[0], abs=1e-9)
    assert les.questions[1].answer(les.setup) == pytest.approx(100 * zs[-1], abs=1e-9)
    assert les.questions[2].answer(les.setup) == "less damped"


def _sigma_min_obs(lin: om.LinearModel, lam: complex, c: np.ndarray) -> float:
    M = np.vstack([lam * np.eye(lin.A.shape[0]) - lin.A, c[None, :]])
    return float(np.linalg.svd(M, compute_uv=False)[-1])


def test_lesson_units_delta_over_omega_is_omega0_over_lambda() -> None:
    les = ls.lesson("units")
    assert "Δω = (dδ/dt)/ω0" in _text(les) and "|Δω| = |λ|/ω0 · |Δδ|" in _text(les)
    (f0,) = _find(r"ω0 = 2π·(\d+) rad/s", les)
    assert float(f0) == P0.f0
    a = _analysis(les.setup.inputs())
    m = a.measures
    ratio = m.obs_geom[m.outputs.index("delta")] / m.obs_geom[m.outputs.index("omega")]
    assert ratio == pytest.approx(W0 / abs(a.em), rel=1e-6)      # the kinematic relation
    assert les.questions[0].answer(les.setup) == pytest.approx(ratio, rel=1e-12)
    (pct,) = _find(r"within (\d+) %", les)
    assert les.questions[0].tol == 0.0 and float(pct) == 2       # check_answer's 2 % default
    (deg,) = _find(r"(\d+)/π \(radians vs degrees\)", les)
    assert float(deg) == 180 and les.questions[1].answer(les.setup) == "ω0 / |λ_EM|"
    (one,) = _find(r"(\d+) \(they are equally observable\)", les)
    assert float(one) == 1 and abs(ratio - 1) > 10
    # the paper's measure keeps δ above ω, but is not unit-free: ω in rad/s moves it
    assert m.observability[m.outputs.index("delta")] > m.observability[m.outputs.index("omega")]
    c_w = a.lin.c("omega")
    s_pu, s_rad = _sigma_min_obs(a.lin, a.em, c_w), _sigma_min_obs(a.lin, a.em, W0 * c_w)
    assert s_pu == pytest.approx(m.observability[m.outputs.index("omega")], rel=1e-6)
    assert s_rad > 10 * s_pu
    assert les.setup.measure == "geometric"


def test_lesson_itae_the_lowest_itae_after_the_papers_fault_at_heavy() -> None:
    les = ls.lesson("itae")
    cycles, t_fault = _find(r"then a (\d+)-cycle fault at the infinite bus at (\d+) s", les)
    sc = om.scenarios.PRESETS[les.setup.disturbance]()
    fault = next(e for e in sc.events if type(e).__name__ == "Fault")
    assert fault.t == float(t_fault) and fault.cycles == float(cycles)
    assert om.simulation.metrics.METRIC_LABELS["itae_omega"][2] == "lower" and "lower ITAE is better" in \
        _text(les)
    a = _analysis(les.setup.inputs())
    assert a.inputs.Pw == om.HEAVY.Pw
    itae, status = {}, {}
    for kind in pr.CONTROLLER_KINDS:
        spec = les.setup.controller(kind)
        res = pr.run_simulation(a, pr.DisturbanceSpec(preset=les.setup.disturbance),
                                pr.make_controller(spec, a))
        status[kind] = res.status
        itae[kind] = float(np.trapezoid(res.t * np.abs(res.y["omega"]), res.t))
    assert status["none"] == "pole_slip"
    assert les.questions[0].answer(les.setup) == "it slips a pole"
    ok = {k: v for k, v in itae.items() if status[k] == "ok"}
    assert les.questions[1].answer(les.setup) == min(ok, key=ok.__getitem__)
    for k, v in ok.items():
        assert ls.itae_by_kind(les.setup)[k][1] == pytest.approx(v, rel=1e-9)


def test_lesson_limit_m2_headroom_and_time_at_limit_at_heavy() -> None:
    les = ls.lesson("limit")
    (lim,) = _find(r"its own limit is ±(\d+(?:\.\d+)?)", les)
    assert pr.actuator_limits(les.setup.controller()) == (-float(lim), float(lim))
    two, three = _find(r"maximum (\d)/√(\d) at this point", les)
    assert P0.M_max == pytest.approx(float(two) / math.sqrt(float(three)))
    (dec,) = _find(r"\(to (\d) decimals\)", les)
    (pm,) = _find(r"in % of the run \(±(\d)\)", les)
    assert les.questions[0].tol == 1.5 * 10 ** -int(dec) and les.questions[1].tol == float(pm)
    a = _analysis(les.setup.inputs())
    down, up = om.headroom(a.op, "M2")
    assert up < 0.5 * float(lim) < down                       # "close to its maximum"
    assert les.questions[0].answer(les.setup) == pytest.approx(up, abs=1e-12)
    ctrl = pr.make_controller(les.setup.controller(), a)
    res = pr.run_simulation(a, pr.DisturbanceSpec(preset=les.setup.disturbance), ctrl)
    assert res.status == "ok"
    clipped = np.abs(res.y["u_cmd"] - res.y["u"]) > 1e-9
    assert clipped.any() and float(np.max(res.y["u_cmd"])) > up   # the limit does bind
    assert float(np.max(res.y["u"])) <= up + 1e-9
    assert les.questions[1].answer(les.setup) == pytest.approx(res.metrics["time_at_limit_pct"])
    assert 0 < res.metrics["time_at_limit_pct"] < 100
    assert les.questions[2].answer(les.setup) == "never above the headroom"
    assert "in the u chart the applied signal is solid, the commanded dashed" in _text(les)
    series = views.u_series({}, {"lead-lag"})
    applied = next(x for x in series if x["label"] == "lead-lag applied")
    commanded = next(x for x in series if x["label"] == "lead-lag commanded")
    assert "dash" not in applied and commanded["dash"]


# ------------------------------------------------------------------ the page
_spec = importlib.util.spec_from_file_location("owpp_dash_harness_lessons",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)


@pytest.fixture
def client() -> Iterator[Any]:
    h = _harness.Harness()
    c = h.connect()
    c.settle()
    yield c
    c.close()
    h.close()


def test_set_up_puts_the_lesson_into_the_controls_and_the_analysis_follows(client: Any) -> None:
    k, view = client.controls, client.views.lessons
    client.set(k.wind, "voltage-dependent (const. impedance)")     # something to undo
    client.set(k.sliders["Pw"], 0.3)
    client.settle()
    les = ls.lesson("limit")
    client.set(view.picker, les.title)
    client.wait_for(lambda: view.folders["limit"].visible and not view.folders["zero"].visible,
                    what="the picker to show the lesson")
    client.click(view.setup_button)
    client.wait_for(lambda: k.sliders["Pw"].value == pytest.approx(om.HEAVY.Pw),
                    what="Set up to move the sliders")
    r = client.settle()
    for name, value in lv.setup_values(les.setup).items():
        h = k.sliders[name.split(":")[1]] if name.startswith("slider:") else getattr(k, name)
        assert h.value == value, name
    assert isinstance(r, pa.Analysis) and r.inputs == les.setup.inputs()
    assert r.em == pytest.approx(_analysis(les.setup.inputs()).em, rel=1e-9)
    assert f"up {om.headroom(r.op, 'M2')[1]:.3g} pu" in k.ctrl_md.content   # "read the headroom"
    zeta = r.modes.damping[r.modes.em_index]
    assert f"ζ = {zeta * 100:.2f} %" in k.status.content     # lesson 2: "the status line gives ζ in %"
    client.set(view.answers[("limit", 0)], f"{om.headroom(r.op, 'M2')[1]:.3f}")
    client.click(view.checks[("limit", 0)])
    client.wait_for(lambda: view.verdicts[("limit", 0)].content.startswith("✅"),
                    what="the verdict")
    client.set(view.answers[("limit", 0)], "1e9x")
    client.click(view.checks[("limit", 0)])
    client.wait_for(lambda: "not a number" in view.verdicts[("limit", 0)].content,
                    what="the refusal")


def test_a_choice_question_shows_no_answer_before_one_is_chosen(client: Any) -> None:
    from owpp_dash.views.lesson_view import CHOOSE

    view = client.views.lessons
    choice = [(key, i) for (key, i), h in view.answers.items() if hasattr(h, "options")]
    assert choice
    for key, i in choice:
        assert view.answers[(key, i)].value == CHOOSE
    key, i = choice[0]
    client.click(view.checks[(key, i)])
    client.wait_for(lambda: "Choose an answer first" in view.verdicts[(key, i)].content,
                    what="the request to choose")
