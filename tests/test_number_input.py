"""Typed numbers: read exactly as typed, or refused with a sentence naming field, text and range."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest
from hypothesis import given
from hypothesis import strategies as st

import owpp_model as om
from owpp_dash.controls import panel as ctl
from owpp_dash.controls.number_input import (
    NumberInputError,
    NumberSpec,
    format_number,
    parse_number,
    refusal,
)

KA = ctl.NUMBER_FIELDS["KA"][0]
X3 = ctl.NUMBER_FIELDS["X3"][0]


@pytest.mark.parametrize("text,value", [
    ("1e-3", 1e-3), ("1.2", 1.2), ("−0.5", -0.5), (" 3 ", 3.0), ("+2", 2.0), ("1E3", 1000.0),
    ("0", 0.0), (".5", 0.5), ("5.", 5.0), ("-1.5e+2", -150.0), ("\t7\u00a0", 7.0),
])
def test_accepts_what_people_type_as_exactly_that_number(text: str, value: float) -> None:
    assert parse_number(text) == value


@pytest.mark.parametrize("text,words", [
    ("1,2", "use a point as the decimal separator (1.2)"),
    ("", "the box is empty"),
    ("   ", "the box is empty"),
    ("abc", "“abc” is not a number"),
    ("nan", "“nan” is not a number"),
    ("inf", "“inf” is not a number"),
    ("-Infinity", "“-Infinity” is not a number"),
    ("1_000", "“1_000” is not a number"),
    ("1e", "“1e” is not a number"),
    ("1.2.3", "“1.2.3” is not a number"),
    ("٣", "“٣” is not a number"),               # a digit, but not one people type here
    ("0x10", "“0x10” is not a number"),
])
def test_refuses_what_is_not_a_number_and_says_why(text: str, words: str) -> None:
    with pytest.raises(NumberInputError) as err:
        parse_number(text, KA)
    msg = str(err.value)
    assert msg.startswith("KA exciter gain: ") and words in msg
    if "separator" not in msg:
        assert "0 ≤ KA ≤ 1000 pu" in msg


@pytest.mark.parametrize("name,text", [
    ("KA", "1e9"), ("KA", "-1"), ("KA", "1000.0001"), ("KA", "1e999"),
    ("X3", "0"), ("X3", "-0.6"), ("X3", "5.01"), ("D", "-0.5"), ("D", "101"),
    ("zeta", "0"), ("zeta", "1"), ("zeta", "1.5"), ("t_end", "0"), ("t_end", "301"),
    ("fault_cycles", "0"), ("fault_cycles", "51"), ("fault_t", "-1"), ("dPm", "1.5"),
])
def test_refuses_values_outside_the_fields_range_naming_field_text_and_range(
        name: str, text: str) -> None:
    spec = ctl.NUMBER_FIELDS[name][0]
    with pytest.raises(NumberInputError) as err:
        parse_number(text, spec)
    msg = str(err.value)
    assert msg.startswith(spec.label + ": ")
    assert f"“{text}” is outside the allowed range {spec.range_text()}" in msg
    assert spec.reason in msg


@pytest.mark.parametrize("name,text,value", [
    ("KA", "0", 0.0), ("KA", "1000", 1000.0), ("X3", "1e-3", 1e-3), ("X3", "5", 5.0),
    ("D", "0", 0.0), ("D", "100", 100.0), ("zeta", "0.999", 0.999), ("zeta", "1e-3", 1e-3),
    ("t_end", "300", 300.0), ("fault_cycles", "0.5", 0.5), ("fault_t", "0", 0.0),
    ("dPm", "−1", -1.0),
])
def test_accepts_the_ends_and_the_inside_of_each_range(name: str, text: str,
                                                       value: float) -> None:
    assert parse_number(text, ctl.NUMBER_FIELDS[name][0]) == value


def test_every_field_documents_its_range_and_starts_inside_it() -> None:
    assert set(ctl.NUMBER_FIELDS) == {"KA", "D", "X3", "zeta", "dPm", "fault_t",
                                      "fault_cycles", "t_end"}
    for name, (spec, initial, hint) in ctl.NUMBER_FIELDS.items():
        assert spec.reason and hint, name
        assert spec.contains(initial), name
        assert parse_number(format_number(initial), spec) == initial, name
    assert X3.range_text() == "0 < X3 ≤ 5 pu"
    assert ctl.NUMBER_FIELDS["zeta"][0].range_text() == "0 < ζ < 1"
    assert ctl.NUMBER_FIELDS["t_end"][0].range_text() == "0 < t ≤ 300 s"


def test_the_range_reasons_are_true_of_the_model() -> None:
    """D = 100 pu: the EM mode is no longer an oscillation at Table 1's points;
    X3 = 5 pu: the line carries at most Vm·VB/X3 = 0.2 pu (the solver's limit)."""
    for cond in (om.LIGHT, om.HEAVY):
        p = dataclasses.replace(om.SystemParams(), D=100.0)
        modes = om.modal_analysis(om.linearize(om.solve_operating_point(p, cond)))
        assert modes.em.imag == 0.0 and modes.damping[modes.em_index] == pytest.approx(1.0)
    p = dataclasses.replace(om.SystemParams(), X3=5.0)
    with pytest.raises(om.InfeasibleOperatingPointError, match=r"Vm\*VB/X3 = 0.2 pu"):
        om.solve_operating_point(p, dataclasses.replace(om.LIGHT, P=0.1, Pw=0.11))
    om.solve_operating_point(p, dataclasses.replace(om.LIGHT, P=0.1, Pw=0.09))


def test_refusal_names_the_value_that_stays_in_force() -> None:
    with pytest.raises(NumberInputError) as err:
        parse_number("1e9", KA)
    text = refusal(str(err.value), KA, 140.0)
    assert text.endswith("The last valid value, 140 pu, stays in force.")
    assert "“1e9”" in text and "0 ≤ KA ≤ 1000 pu" in text


@pytest.mark.parametrize("value,text", [
    (140.0, "140"), (0.001, "0.001"), (1e-9, "1e-09"), (-0.5, "-0.5"), (0.15, "0.15"),
    (1e16, "1e+16"), (0.1 + 0.2, "0.30000000000000004"),
])
def test_format_number_is_the_canonical_repr_exact_text(value: float, text: str) -> None:
    assert format_number(value) == text
    assert parse_number(text) == value


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_set_number_round_trips_every_finite_float_exactly(x: float) -> None:
    handle = SimpleNamespace(value="")
    ctl.set_number(handle, x)                     # type: ignore[arg-type]
    back = parse_number(handle.value)
    assert back == x and math.copysign(1.0, back) == math.copysign(1.0, x)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_set_number_refuses_what_no_field_can_hold(bad: float) -> None:
    with pytest.raises(ValueError, match="finite"):
        ctl.set_number(SimpleNamespace(value=""), bad)      # type: ignore[arg-type]


def test_a_spec_with_open_and_closed_ends() -> None:
    s = NumberSpec("Gain", "K", "", -1.0, 1.0, lo_open=True)
    assert not s.contains(-1.0) and s.contains(1.0) and not s.contains(math.nan)
    assert s.range_text() == "−1 < K ≤ 1"
