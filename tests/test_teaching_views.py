"""The *Mode & controller* tab: mode shape, participation, gain locus, parameter table, the session.

The numbers are compared with ``owpp_model`` evaluated here (the eigenvectors of
``modal_analysis``, the designs' own closed-loop eigenvalues, ``describe_loop``
on a controller whose gain is really scaled). The in-process harness checks
what the tab shows after an analysis and after a change of the controller. The
facts its texts state are checked in tests/test_teaching_tab_texts.py.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.content import names
from owpp_dash.figures import teaching as ft
from owpp_dash.figures import to_go
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views import mode_controller_view as tv
from owpp_model.analysis.mode_shape import mode_shape, normalise_shape
from owpp_model.controllers.lead_lag.controller import describe_loop
from owpp_model.controllers.locus import DEFAULT_GAINS, gain_locus
from owpp_model.model.params import PARAM_INFO

POINTS = {"light": om.LIGHT, "heavy": om.HEAVY}
LL = pr.ControllerSpec(kind="lead-lag")
PSS_W = pr.ControllerSpec(kind="PSS", input="Upss", output="omega")
PSS_PE = pr.ControllerSpec(kind="PSS", input="Upss", output="Pe")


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


# ------------------------------------------------------------------ mode shape
@pytest.mark.parametrize("changes", [{}, {"hvdc": False}, {"converter_frame": "network"}])
@pytest.mark.parametrize("point", ["light", "heavy"])
def test_mode_shape_is_the_em_eigenvector_of_modal_analysis_normalised(point: str,
                                                                       changes: dict) -> None:
    a = _analysis(POINTS[point], **changes)
    modes = a.modes
    ms = mode_shape(modes)
    v = modes.right[:, modes.em_index]
    ratio = ms.shape / v                                     # one complex factor for every state
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)
    assert ms.eigenvalue == modes.em and ms.index == modes.em_index
    assert np.max(ms.magnitude) == pytest.approx(1.0, abs=1e-15)          # largest is 1
    k = modes.states.index("delta")
    assert ms.shape[k].real > 0 and ms.shape[k].imag == pytest.approx(0.0, abs=1e-15)  # δ at 0°
    np.testing.assert_allclose(a.lin.A @ ms.shape, ms.eigenvalue * ms.shape, atol=1e-10)
    np.testing.assert_allclose(ms.participation, modes.participation[:, modes.em_index])
    assert ms.participation.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(ms.participation >= 0)


def test_mode_shape_of_another_mode_and_the_errors(light: pa.Analysis) -> None:
    m = light.modes
    other = next(k for k in range(len(m.eigenvalues)) if k != m.em_index)
    ms = mode_shape(m, other, reference="Vdc")
    assert ms.eigenvalue == m.eigenvalues[other] and abs(np.angle(ms.shape[4])) < 1e-12
    with pytest.raises(ValueError, match="unknown reference state"):
        mode_shape(m, reference="speed")
    with pytest.raises(ValueError, match="outside"):
        mode_shape(m, 99)
    with pytest.raises(ValueError, match="does not move"):
        normalise_shape(np.array([0.0, 1.0 + 1.0j]), 0)


# ------------------------------------------------------------------ gain locus
@pytest.mark.parametrize("spec", [LL, PSS_W, PSS_PE,
                                  pr.ControllerSpec(kind="lead-lag", design="optimised")],
                         ids=lambda s: s.label())
@pytest.mark.parametrize("point", ["light", "heavy"])
def test_gain_locus_is_the_open_loop_at_0_and_the_design_at_1(point: str,
                                                              spec: pr.ControllerSpec) -> None:
    a = _analysis(POINTS[point])
    ctrl = pr.make_controller(spec, a)
    loc = gain_locus(a.lin, ctrl, DEFAULT_GAINS, a.modes)
    assert loc.gains.size == 41 and loc.gains[20] == 1.0 and loc.gains[40] == 2.0
    assert loc.at(0.0) == a.modes.em                                   # open loop
    assert loc.at(1.0) == pytest.approx(complex(ctrl.design["em_closed_loop"]), abs=1e-9)
    np.testing.assert_allclose(np.sort_complex(loc.eigenvalues[20]),
                               np.sort_complex(ctrl.design["closed_loop_eigenvalues"]), atol=1e-9)
    # at 0 the sampled loop holds the plant's modes (held exactly: ln e^{λTs}/Ts = λ), the
    # controller's own Tustin poles, and the held command and delayed measurements at z = 0
    Ad = ctrl.discrete_ss()[0]
    tustin_poles = np.log(np.linalg.eigvals(Ad).astype(complex)) / ctrl.Ts
    n_dead = 1 + round(ctrl.Td / ctrl.Ts)
    ev0 = loc.eigenvalues[0]
    live = ev0[ev0.real > -1e4]
    assert np.sum(ev0.real <= -1e4) == n_dead
    np.testing.assert_allclose(np.sort_complex(live), np.sort_complex(
        np.concatenate([a.modes.eigenvalues, tustin_poles])), atol=1e-5)


def test_the_locus_is_the_design_loop_with_the_gain_really_scaled(light: pa.Analysis,
                                                                  designs: dict) -> None:
    for ctrl in designs.values():
        loc = gain_locus(light.lin, ctrl)
        for i in (3, 13, 31, 40):
            g = float(loc.gains[i])
            scaled = dataclasses.replace(ctrl, K=g * ctrl.K)
            em = describe_loop(light.lin, scaled)["em_closed_loop"]     # the design's own branch
            assert loc.em[i] == pytest.approx(em, abs=1e-9), (ctrl.output, g)
        late = tuple(f"measurement {k} samples old" for k in range(1, round(ctrl.Td / ctrl.Ts) + 1))
        assert loc.states == (*light.lin.states, "washout", "stage 1", "stage 2", "held command",
                              *late)


def test_the_em_branch_is_followed_and_a_switch_is_where_the_rule_disagrees(light: pa.Analysis,
                                                                          designs: dict) -> None:
    for ctrl in designs.values():
        loc = gain_locus(light.lin, ctrl)
        step = np.abs(np.diff(loc.em))
        assert step.max() < 0.5, ctrl.output              # a continuous branch: no jumps
        kd, kw = 0, 1
        for i in range(1, loc.gains.size):
            part = loc.participation[i][[kd, kw]].sum(axis=0)
            rule = int(np.argmax(np.where(loc.eigenvalues[i].imag >= -1e-12, part, -1)))
            same = abs(loc.eigenvalues[i][rule] - loc.em[i]) <= 1e-9 * max(1.0, abs(loc.em[i]))
            assert bool(loc.switched[i]) == (not same and not loc.defective[i]), (ctrl.output, i)


def test_gain_locus_rejects_bad_gains(light: pa.Analysis, designs: dict) -> None:
    ctrl = designs[LL.label()]
    for bad in ([], [-0.5, 1.0], [np.nan]):
        with pytest.raises(ValueError, match="gain multiples"):
            gain_locus(light.lin, ctrl, bad)
    with pytest.raises(ValueError, match="not on this locus"):
        gain_locus(light.lin, ctrl).at(0.33)


# ------------------------------------------------------------------ figures and tables
def _axis_title(ax: dict) -> str:
    t = ax.get("title", "")
    return t.get("text", "") if isinstance(t, dict) else str(t)


def test_every_figure_has_axis_titles_with_units(light: pa.Analysis, designs: dict) -> None:
    up = tv.teaching_updates(light, LL, designs[LL.label()])
    for spec in up.figures.values():
        to_go(spec)                                          # valid plotly
    compass = up.figures["mode_shape"]["layout"]
    assert "units differ per state" in _axis_title(compass["yaxis"])
    assert compass["yaxis"]["scaleanchor"] == "x"                 # equal scale: true angles
    assert {"0°", "45°", "90°", "180°", "-90°"} <= {a["text"] for a in compass["annotations"]}
    assert any("phase relative to δ (°)" in a["text"]
               for a in up.figures["mode_shape"]["layout"]["annotations"])
    lay = up.figures["participation"]["layout"]
    assert "no unit" in _axis_title(lay["yaxis"]) and "state" in _axis_title(lay["xaxis"])
    lay = up.figures["gain_locus"]["layout"]
    assert _axis_title(lay["xaxis"]) == "real part σ (1/s)"
    assert _axis_title(lay["yaxis"]) == "imaginary part ω (rad/s)"
    none = tv.teaching_updates(light, pr.ControllerSpec(), None, "no loop")
    lay = none.figures["gain_locus"]["layout"]
    assert "(1/s)" in _axis_title(lay["xaxis"]) and "(rad/s)" in _axis_title(lay["yaxis"])


def test_the_compass_draws_the_normalised_shape(light: pa.Analysis) -> None:
    ms = mode_shape(light.modes)
    spec = ft.mode_shape_compass([names.display(s) for s in ms.states], ms.shape,
                                 eigenvalue=ms.eigenvalue)
    for k, tr in enumerate(spec["data"]):
        assert tr["x"] == [0.0, pytest.approx(ms.shape[k].real, abs=1e-12)]
        assert tr["y"] == [0.0, pytest.approx(ms.shape[k].imag, abs=1e-12)]
        assert tr["customdata"][1] == [pytest.approx(abs(ms.shape[k])),
                                       pytest.approx(math.degrees(np.angle(ms.shape[k])))]
        assert tr["name"].startswith(names.display(ms.states[k]) + ":")
    assert "0.379 ∠ 0°" in spec["data"][0]["name"]           # δ at 0°, no "-0°"


def test_the_participation_bars_are_the_em_column(light: pa.Analysis) -> None:
    ms = mode_shape(light.modes)
    up = tv.teaching_updates(light, pr.ControllerSpec())
    np.testing.assert_allclose(up.figures["participation"]["data"][0]["y"], ms.participation)
    assert "| **sum** | | | 1.000 |" in up.markdown["shape"]


def test_the_locus_figure_marks_0_1_and_2_times_the_design(light: pa.Analysis,
                                                           designs: dict) -> None:
    ctrl = designs[PSS_W.label()]
    loc = gain_locus(light.lin, ctrl)
    spec = ft.gain_locus_figure(loc.gains, loc.em, loc.eigenvalues, loc.switched, K=ctrl.K,
                                k_unit="pu/pu")
    marks = {tr["name"].split(":")[0]: tr for tr in spec["data"] if tr.get("mode") == "markers+text"}
    assert set(marks) == {"open loop (0×)", "design (1×)", "2× design"}
    for g, label in ((0.0, "open loop (0×)"), (1.0, "design (1×)"), (2.0, "2× design")):
        lam = loc.at(g)
        assert marks[label]["x"] == [lam.real] and marks[label]["y"] == [lam.imag]
        assert f"K = {g * ctrl.K + 0.0:.3g} pu/pu" in marks[label]["name"]
    x0, x1 = spec["layout"]["xaxis"]["range"]
    assert x0 < min(loc.em.real) and max(loc.em.real.max(), 0.0) < x1   # no switch: all shown


def test_a_switch_breaks_the_path_and_is_said(light: pa.Analysis, designs: dict) -> None:
    ctrl = designs[LL.label()]
    loc = gain_locus(light.lin, ctrl)
    spec = ft.gain_locus_figure(loc.gains, loc.em, loc.eigenvalues, loc.switched, K=ctrl.K,
                                k_unit="pu/rad")
    path = next(tr for tr in spec["data"] if tr["name"] == "EM mode (EM rule)")
    assert path["x"].count(None) == int(loc.switched.sum())
    i = int(np.flatnonzero(loc.switched)[0])
    note = next(a["text"] for a in spec["layout"]["annotations"] if "EM rule follows" in a["text"])
    assert f"From {loc.gains[i]:g}×" in note and f"{loc.em[-1].real:.2f}" in note


def test_an_unstable_other_closed_loop_mode_is_warned(light: pa.Analysis, designs: dict) -> None:
    heavy = _analysis(om.HEAVY)
    warned = []
    for a, ctrl in ((heavy, pr.make_controller(pr.ControllerSpec(kind="lead-lag", output="Vt"), heavy)),
                    (light, designs[LL.label()]), (light, designs[PSS_W.label()])):
        loc = gain_locus(a.lin, ctrl)
        others = [np.delete(ev, [i, int(np.argmin(np.abs(ev - np.conj(ev[i]))))])
                  for ev, i in zip(loc.eigenvalues, loc.em_index, strict=True)]
        worst = np.array([ev[np.argmax(ev.real)] for ev in others])
        np.testing.assert_allclose(loc.least_stable_other(), worst)
        bad = [g for g, w in zip(loc.gains, worst, strict=True) if w.real > 1e-9]
        spec = ft.gain_locus_figure(loc.gains, loc.em, loc.eigenvalues, loc.switched, K=ctrl.K,
                                    k_unit="pu/pu", least_stable=loc.least_stable_other())
        notes = [x["text"] for x in spec["layout"]["annotations"] if x["text"].startswith("⚠")]
        if bad:
            assert notes == [f"⚠ another closed-loop mode is unstable from {bad[0]:g}× (at 2×: "
                             f"{worst[-1].real:.2f} ± j{abs(worst[-1].imag):.2f} 1/s)"]
        else:
            assert notes == []
        warned.append(bool(notes))
    assert warned == [True, False, False]      # heavy, lead-lag M2 → Vt: 1.15× destabilises a mode


def test_the_parameter_table_lists_every_field_with_its_unit() -> None:
    fields = [f.name for f in dataclasses.fields(om.SystemParams)]
    assert list(PARAM_INFO) == fields
    assert all(unit.strip() and meaning.strip() for unit, meaning in PARAM_INFO.values())
    a = _analysis(KA=60.0, dc_link="base admittance")
    table = ft.params_table(tv.params_rows(a.params))
    for name in fields:
        unit = PARAM_INFO[name][0]
        value = f"{getattr(a.params, name):.4g}"
        row = next(r for r in table.splitlines() if r.startswith(f"| `{name}` |"))
        assert value in row and f"| {unit} |" in row, row
        assert ("✎" in row) is (name in ("KA", "Cdc")), row


def test_the_controller_table_has_the_parameters_with_units(light: pa.Analysis,
                                                            designs: dict) -> None:
    ctrl = designs[LL.label()]
    rows = dict(tv.controller_rows(ctrl, LL, light))
    assert rows["gain K"] == f"{ctrl.K:.4g} pu/rad" and rows["washout Tw"] == f"{ctrl.Tw:g} s"
    for i, (t1, t2) in enumerate(ctrl.stage_list, 1):
        assert rows[f"stage {i}: T1 / T2"].startswith(f"{t1:.3g} s / {t2:.3g} s")
    assert rows["output limits"] == f"{ctrl.u_min:+.3g} … {ctrl.u_max:+.3g} pu"
    w = abs(light.em.imag)
    h = ctrl.transfer(1j * w)
    key = next(k for k in rows if k.startswith("H(jω)"))
    assert rows[key].startswith(f"{abs(h):.3g} pu/rad")
    em = complex(ctrl.design["em_closed_loop"])
    assert f"{em.real:+.3f} ± j{abs(em.imag):.3f}" in rows["EM mode, closed loop (design)"]


# ------------------------------------------------------------------ the tab in a session
_spec = importlib.util.spec_from_file_location("owpp_dash_harness_teaching",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    h = _harness.Harness()
    c = h.connect()
    c.settle()
    yield c
    h.close()


def _tab(c: Any) -> dict[str, Any]:
    t = c.views.teaching
    return {"shape": t.shape_fig.figure.spec, "part": t.part_fig.figure.spec,
            "locus": t.locus_fig.figure.spec, "ctrl": t.ctrl_md.content, "eig": t.eig_md.content,
            "params": t.params_md.content, "stale": t.stale_md.content}


def test_the_tab_is_filled_after_an_analysis_and_follows_the_controller(client: Any) -> None:
    k = client.controls
    a = client.settle()
    assert isinstance(a, pa.Analysis) and k.ctrl_kind.value == "lead-lag"
    tab = _tab(client)
    ms = mode_shape(a.modes)
    assert [tr["customdata"][1][0] for tr in tab["shape"]["data"]] == pytest.approx(
        list(ms.magnitude))
    assert tab["part"]["data"][0]["y"] == pytest.approx(list(ms.participation))
    ll = om.design_lead_lag(a.lin, "M2", "delta", 0.15, u_min=-0.1, u_max=0.1)
    star = next(tr for tr in tab["locus"]["data"] if tr["name"].startswith("design (1×)"))
    em = complex(ll.design["em_closed_loop"])
    assert star["x"][0] == pytest.approx(em.real, abs=1e-9)
    assert f"{ll.K:.4g} pu/rad" in tab["ctrl"] and "**EM**" in tab["eig"]
    assert "`Cdc`" in tab["params"] and tab["stale"] == ""
    assert set(client.views.figures()) >= {"mode_shape", "participation", "gain_locus"}

    client.set(k.ctrl_kind, "PSS")
    client.settle()
    tab = _tab(client)
    pss = om.design_pss(a.lin, "omega", 0.15)
    star = next(tr for tr in tab["locus"]["data"] if tr["name"].startswith("design (1×)"))
    assert star["x"][0] == pytest.approx(complex(pss.design["em_closed_loop"]).real, abs=1e-9)
    assert f"{pss.K:.4g} pu/pu" in tab["ctrl"] and "PSS Upss → Δω" in tab["ctrl"]

    client.set(k.ctrl_kind, "none")
    client.settle()
    tab = _tab(client)
    assert tab["locus"]["data"] == [] and "choose a PSS or a lead-lag" in tab["ctrl"]
    assert tab["shape"]["data"]                                   # the mode shape stays

    client.set(k.sliders["P"], 1.5)                                 # infeasible
    r = client.settle()
    assert isinstance(r, pa.Infeasible)
    assert "STALE" in client.views.teaching.stale_md.content
    client.set(k.sliders["P"], pa.DashInputs().P)
    client.set(k.ctrl_kind, "lead-lag")
    client.settle()
    assert client.views.teaching.stale_md.content == ""
