"""The facts the *Mode & controller* tab's texts and the simulation-model text state, checked on the model.

As in tests/test_teaching_texts.py, the claims are read out of
``owpp_dash/content/texts.py`` (``TEACH_MODE_SHAPE``, ``TEACH_LOCUS``, ``TEACH_PARAMS``,
``TEACH_SIM_MODEL``), so a text edited to say something else fails until the
model agrees.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.content import texts
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_model.analysis.eigen import eigen, em_index
from owpp_model.analysis.mode_shape import mode_shape, normalise_shape
from owpp_model.controllers.locus import closed_loop_stack, gain_locus
from owpp_model.controllers.sampled_loop import default_delay

POINTS = {"light": om.LIGHT, "heavy": om.HEAVY}
LL = pr.ControllerSpec(kind="lead-lag")
PSS_W = pr.ControllerSpec(kind="PSS", input="Upss", output="omega")


def _analysis(cond: om.OperatingConditions = om.LIGHT, **changes: Any) -> pa.Analysis:
    a = pa.analyse(pa.DashInputs(Pw=cond.Pw, Qw=cond.Qw, P=cond.P, Vt=cond.Vt, **changes))
    assert isinstance(a, pa.Analysis)
    return a


@pytest.fixture(scope="module")
def light() -> pa.Analysis:
    return _analysis(om.LIGHT)


@pytest.fixture(scope="module")
def designs(light: pa.Analysis) -> dict[str, Any]:
    return {s.label(): pr.make_controller(s, light) for s in (LL, PSS_W)}


def _plain(text: str) -> str:
    return " ".join(text.split()).replace("−", "-")


SHAPE = _plain(texts.TEACH_MODE_SHAPE)
LOCUS = _plain(texts.TEACH_LOCUS)
SIMTXT = _plain(texts.TEACH_SIM_MODEL)


@pytest.mark.parametrize("point", ["light", "heavy"])
def test_mode_shape_text_facts_at_the_table_1_points(point: str) -> None:
    a = _analysis(POINTS[point])
    ms = mode_shape(a.modes)
    lam, w0 = ms.eigenvalue, a.params.omega0
    k = {s: i for i, s in enumerate(ms.states)}
    assert "Δω = λ δ / ω0" in SHAPE and "under 1 % at 50 Hz" in SHAPE and a.params.f0 == 50.0
    assert ms.shape[k["omega"]] / ms.shape[k["delta"]] == pytest.approx(lam / w0, rel=1e-9)
    assert abs(lam) / w0 < 0.01
    assert "a little under 90° while the mode grows" in SHAPE
    assert lam.real > 0 and 80.0 < ms.phase_deg[k["omega"]] < 90.0
    assert "Δω has the shortest arrow and Efd the longest" in SHAPE
    assert int(np.argmin(ms.magnitude)) == k["omega"] and int(np.argmax(ms.magnitude)) == k["Efd"]
    assert "δ and Δω carry over 0.4 each" in SHAPE
    assert ms.participation[k["delta"]] > 0.4 and ms.participation[k["omega"]] > 0.4
    score = a.modes.participation[0] + a.modes.participation[1]       # how the EM mode is recognised
    upper = a.modes.eigenvalues.imag >= 0
    assert int(np.argmax(np.where(upper, score, -1))) == a.modes.em_index


def test_over_90_degrees_once_the_mode_is_damped() -> None:
    assert "over 90° once it is damped" in SHAPE
    a = _analysis(om.LIGHT, D=10.0)
    ms = mode_shape(a.modes)
    assert ms.eigenvalue.real < 0 and 90.0 < ms.phase_deg[1] < 100.0


def test_participation_does_not_depend_on_units_but_the_lengths_do(light: pa.Analysis) -> None:
    assert "rescaling a state leaves it unchanged" in SHAPE
    assert "lengths compare only within this unit convention" in SHAPE
    T = np.diag([180 / math.pi, light.params.omega0, 1.0, 1.0, 1.0])   # δ in deg, Δω in rad/s
    m = eigen(T @ light.lin.A @ np.linalg.inv(T), strict=True)
    k = int(em_index(m.eigenvalues, m.participation, 0, 1))
    np.testing.assert_allclose(m.participation[:, k], mode_shape(light.modes).participation,
                               atol=1e-9)
    rescaled = normalise_shape(m.right[:, k], 0)
    assert not np.allclose(np.abs(rescaled), mode_shape(light.modes).magnitude, atol=1e-3)
    np.testing.assert_allclose(np.angle(rescaled), np.angle(mode_shape(light.modes).shape),
                               atol=1e-9)                                 # angles are unit-free


def test_locus_text_facts(light: pa.Analysis, designs: dict) -> None:
    assert ("plus one for the washout and one per stage, one for the held command and one per "
            "sample of delay") in LOCUS
    assert "(20 ms for a signal measured away from its actuator)" in LOCUS
    for ctrl in designs.values():
        nd = round(ctrl.Td / ctrl.Ts)
        assert ctrl.Td == default_delay(ctrl.input, ctrl.output)
        n = len(light.lin.states) + 1 + len(ctrl.stage_list) + 1 + nd
        assert closed_loop_stack(light.lin, ctrl, [1.0]).shape == (1, n, n)
        s = 0.3 + 2.0j
        h = ctrl.K * s * ctrl.Tw / (1 + s * ctrl.Tw)
        for t1, t2 in ctrl.stage_list:
            h *= (1 + s * t1) / (1 + s * t2)
        assert ctrl.transfer(s) == pytest.approx(h)                   # the H(s) the text writes
    assert "at 0× the loop is open and the EM mode is the open loop's" in LOCUS
    assert "at 1× it is the design's closed-loop EM mode" in LOCUS   # checked in the locus tests
    (stated,) = re.search(r"lead-lag M2 → δ from about ([\d.]+)×", LOCUS).groups()  # type: ignore[union-attr]
    loc = gain_locus(light.lin, designs[LL.label()])
    first = float(loc.gains[np.flatnonzero(loc.switched)[0]])
    assert first == pytest.approx(float(stated), abs=0.05)
    assert np.abs(np.diff(loc.em)).max() < 0.5                       # "its path never jumps"
    assert "for the PSS on Δω it does not happen" in LOCUS
    assert not gain_locus(light.lin, designs[PSS_W.label()]).switched.any()


def test_params_text_facts() -> None:
    text = _plain(texts.TEACH_PARAMS)
    assert "except f0 = 50 Hz" in text and om.SystemParams().f0 == 50.0
    assert "KA, D, X3 and Cdc follow *Advanced parameters*" in text
    moved = pa.DashInputs(KA=60.0, D=2.0, X3=0.5, dc_link="base admittance").params()
    base = om.SystemParams()
    changed = {f.name for f in dataclasses.fields(base) if getattr(moved, f.name) != getattr(base, f.name)}
    assert changed == {"KA", "D", "X3", "Cdc"}
    assert pa.DashInputs().params() == base


def _runs(a: pa.Analysis, preset: str, spec: pr.ControllerSpec) -> tuple[Any, Any]:
    out = []
    for model in ("nonlinear", "linear"):
        ctrl = pr.make_controller(spec, a)
        out.append(pr.run_simulation(a, pr.DisturbanceSpec(preset=preset, model=model), ctrl))
    return out[0], out[1]


def test_sim_model_text_linear_run_grows_at_the_em_rate(light: pa.Analysis) -> None:
    assert "grows at the EM mode's rate and frequency" in SIMTXT
    r = pr.run_simulation(light, pr.DisturbanceSpec(preset="step_Pm", model="linear"), None)
    t, w = r.t, r.y["omega"]
    k = np.flatnonzero((w[1:-1] > w[:-2]) & (w[1:-1] >= w[2:])) + 1
    k = k[t[k] > 1.0]                                     # successive maxima after the first swing
    assert k.size >= 3
    sigma = np.diff(np.log(w[k])) / np.diff(t[k])
    np.testing.assert_allclose(sigma, light.em.real, rtol=0.03)
    np.testing.assert_allclose(2 * np.pi / np.diff(t[k]), light.em.imag, rtol=0.01)


def test_sim_model_text_small_steps_agree_with_a_controller_and_part_without(
        light: pa.Analysis) -> None:
    assert "within a tenth of the swing of each other" in SIMTXT and "the two part" in SIMTXT
    assert "(ΔM2 = 0.01, ΔPw = 0.1)" in SIMTXT
    steps = {e.input: e.value for e in om.scenarios.paper_linear().events}
    assert steps == {"M2": 0.01, "Pw": 0.1}
    d0 = light.op.x["delta"]
    for spec, agree in ((LL, True), (PSS_W, True), (pr.ControllerSpec(), False)):
        nl, li = _runs(light, "paper_linear", spec)
        n = min(nl.t.size, li.t.size)
        diff = np.max(np.abs(nl.y["delta"][:n] - li.y["delta"][:n]))
        swing = np.max(np.abs(nl.y["delta"][:n] - d0))
        assert bool(diff < 0.1 * swing) is agree, (spec.kind, diff, swing)


def test_sim_model_text_only_the_nonlinear_rotor_slips_and_only_it_takes_a_fault(
        light: pa.Analysis) -> None:
    assert "after ΔPm = 0.05 pu without a controller the nonlinear rotor slips within 10 s" in SIMTXT
    nl, li = _runs(light, "step_Pm", pr.ControllerSpec())
    assert nl.status == "pole_slip" and nl.t[-1] < 10.0
    assert li.status == "unstable" and li.t[-1] == pytest.approx(10.0)
    assert "only the nonlinear model takes one" in SIMTXT
    with pytest.raises(ValueError, match="not a small disturbance"):
        pr.run_simulation(light, pr.DisturbanceSpec(preset="fault", model="linear"), None)
    assert pr.run_simulation(light, pr.DisturbanceSpec(preset="fault"), None).t.size > 10


def test_sim_model_text_both_clip_to_the_limits_and_the_headroom(light: pa.Analysis) -> None:
    assert "Both clip the controller's output to its limits and to the actuator's headroom" in SIMTXT
    down, up = om.headroom(light.op, "M2")
    assert up < 0.1                                   # M2 sits near M_max: headroom below the limit
    for model in ("nonlinear", "linear"):
        ctrl = pr.make_controller(LL, light)
        r = pr.run_simulation(light, pr.DisturbanceSpec(preset="step_Pm", model=model), ctrl)
        assert r.status == "ok"
        assert np.max(r.y["u_cmd"]) > up                            # it asked for more …
        assert np.max(r.y["u"]) <= up + 1e-9                       # … and got the headroom
        assert r.metrics["time_at_limit_pct"] > 0, model
        assert np.min(r.y["u"]) >= max(ctrl.u_min, -down) - 1e-9


