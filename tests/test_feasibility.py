"""Feasible ranges of the operating-point sliders: edges that are right to their tolerance."""

from __future__ import annotations

import dataclasses
import threading
from typing import Any

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.controls import input_hints as ih
from owpp_dash.controls import panel as ctl
from owpp_dash.pipeline import analysis as pa
from owpp_model.analysis.feasibility import SearchStopped, feasible_pieces

RANGES = {k: (lo, hi) for k, (_l, lo, hi, _s, _h) in ctl.SLIDERS.items()}
TOL = 1e-3


def _feasible(params: om.SystemParams, cond: om.OperatingConditions,
              opts: om.ModelOptions) -> bool:
    try:
        om.solve_operating_point(params, cond, opts)
    except om.InfeasibleOperatingPointError:
        return False
    return True


@pytest.mark.parametrize("cond", [om.LIGHT, om.HEAVY], ids=["light", "heavy"])
@pytest.mark.parametrize("opts", [om.ModelOptions(), om.ModelOptions(inverter_target="unity_pf"),
                                  om.ModelOptions(hvdc=False)], ids=["paper", "unity_pf", "smib"])
def test_edges_are_feasible_just_inside_and_infeasible_just_outside(
        cond: om.OperatingConditions, opts: om.ModelOptions) -> None:
    p = om.SystemParams()
    box = om.feasible_box(p, cond, opts, RANGES, tol=TOL)
    for name, s in box.items():
        assert s.interval is not None and not s.several, name
        a, b = s.interval
        assert a <= getattr(cond, name) <= b
        for edge, lim, outward in ((a, s.lo, -1.0), (b, s.hi, 1.0)):
            at = dataclasses.replace(cond, **{name: edge})
            assert _feasible(p, at, opts), (name, edge)
            if edge == lim:
                continue                      # the slider's own end, not a limit of the model
            beyond = dataclasses.replace(cond, **{name: edge + outward * TOL})
            assert not _feasible(p, beyond, opts), (name, edge)
        # and a grid across the interval is feasible throughout
        for x in np.linspace(a, b, 9):
            assert _feasible(p, dataclasses.replace(cond, **{name: float(x)}), opts), (name, x)


def test_light_p_is_feasible_up_to_about_0_51_and_says_why_it_ends() -> None:
    s = om.feasible_set(om.SystemParams(), om.LIGHT, None, "P", 0.0, 1.5, tol=TOL)
    a, b = s.interval
    assert a == 0.0 and b == pytest.approx(0.51, abs=0.01)
    assert s.reasons[0] == ""                               # 0 is the slider's end
    assert "inverter modulation index M2" in s.reasons[1]    # the solver's own words
    assert om.feasible_interval(om.SystemParams(), om.LIGHT, None, "P", 0.0, 1.5) == s.interval


def test_the_search_finds_every_piece_of_a_set_that_is_not_an_interval() -> None:
    """A synthetic set (the model has none in the slider ranges): [0.1, 0.3] ∪ [0.55, 0.8]."""
    calls: list[int] = []

    def check(x: np.ndarray) -> tuple[np.ndarray, list[str]]:
        calls.append(x.size)
        ok = ((x >= 0.1) & (x <= 0.3)) | ((x >= 0.55) & (x <= 0.8))
        return ok, ["below" if v < 0.1 else "gap" if v < 0.55 else "above" for v in x]

    pieces, reasons = feasible_pieces(check, 0.0, 1.0, 0.6, n=17, tol=1e-4)
    assert len(pieces) == 2
    for (a, b), (ta, tb) in zip(pieces, [(0.1, 0.3), (0.55, 0.8)], strict=True):
        assert ta <= a <= ta + 1e-4 and tb - 1e-4 <= b <= tb
    assert reasons == [("below", "gap"), ("gap", "above")]
    assert calls[0] == 18                    # the grid and the current value, in one call


def test_a_feasible_set_of_several_pieces_says_so_and_gives_the_one_holding_the_value(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import owpp_model.analysis.feasibility as fe

    def two_pieces(params: Any, cond: Any, o: Any, name: str) -> Any:
        def check(x: np.ndarray) -> tuple[np.ndarray, list[str]]:
            return (x < 0.3) | (x > 0.7), ["" if v < 0.3 or v > 0.7 else "gap" for v in x]
        return check

    monkeypatch.setattr(fe, "_model_check", two_pieces)
    s = fe.feasible_set(om.SystemParams(), dataclasses.replace(om.LIGHT, P=0.9), None, "P",
                        0.0, 1.5)
    assert s.several and len(s.pieces) == 2 and s.interval == s.pieces[1]
    line = ih.feasibility_line({"P": s})
    assert "P 0.71–1.5 (and 1 more piece)" in line
    assert "2 separate pieces" in ih.slider_hints({"P": s})["P"]


def test_an_infeasible_current_value_has_no_interval_but_the_pieces_are_shown() -> None:
    cond = dataclasses.replace(om.LIGHT, P=0.8)
    s = om.feasible_set(om.SystemParams(), cond, None, "P", 0.0, 1.5)
    assert s.interval is None and len(s.pieces) == 1
    assert "P not here (feasible: 0–0.5)" in ih.feasibility_line({"P": s})


def test_bad_arguments_are_refused() -> None:
    p = om.SystemParams()
    with pytest.raises(ValueError, match="cannot search"):
        om.feasible_set(p, om.LIGHT, None, "KA", 0.0, 1.0)
    with pytest.raises(ValueError, match="lo < hi"):
        om.feasible_set(p, om.LIGHT, None, "P", 1.0, 1.0)
    with pytest.raises(ValueError, match="tolerance"):
        om.feasible_set(p, om.LIGHT, None, "P", 0.0, 1.0, tol=0.0)


def test_a_search_stops_when_asked() -> None:
    stop = threading.Event()
    stop.set()
    with pytest.raises(SearchStopped):
        om.feasible_box(om.SystemParams(), om.LIGHT, None, RANGES, stop=stop.is_set)


def test_the_line_under_the_sliders_rounds_inwards_so_every_value_shown_is_feasible() -> None:
    a = pa.analyse(pa.DashInputs())
    sets = ih.feasibility(a.inputs)
    line = ih.feasibility_line(sets)
    assert "Pw 0–1 · Qw −0.6–0.8 · P 0–0.5 · Vt 0.98–1.1 pu" in line
    hints = ih.slider_hints(sets)
    assert hints["P"].startswith(ctl.SLIDERS["P"][4])
    assert "above 0.5: inverter modulation index M2" in hints["P"]
    # the shown ends are feasible (the model, not the text, says so)
    p = a.params
    for name, shown in (("Pw", 1.0), ("P", 0.5), ("Vt", 0.98), ("Vt", 1.1)):
        assert _feasible(p, dataclasses.replace(om.LIGHT, **{name: shown}), a.options), name


def test_without_the_hvdc_link_only_p_and_vt_are_searched() -> None:
    sets = ih.feasibility(pa.DashInputs(hvdc=False))
    assert list(sets) == ["P", "Vt"]
    assert "Pw" not in ih.feasibility_line(sets)
    hints = ih.slider_hints(sets)
    assert hints["Pw"].endswith("Not part of the model without the HVDC link.")
    assert "Feasible here: 0–1.28 pu" in hints["P"]
