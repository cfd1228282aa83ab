"""'M1 has no effect on the EM mode here': the claim, its reason and the model agree."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.content import texts
from owpp_dash.controls import input_hints as ih
from owpp_dash.pipeline import analysis as pa

POINTS = {"light": om.LIGHT, "heavy": om.HEAVY}
DEAD = {"constant_power": {"M1", "delta1", "Qw"}, "constant_impedance": {"delta1"}}


def _plain(text: str) -> str:
    return " ".join(text.split())


def _sigma_rel(a: pa.Analysis, name: str) -> float:
    """σ_min([λI − A, b]) / ‖[λI − A, b]‖₂ from an SVD here (not the dashboard's measures)."""
    lam, A = a.modes.em, a.lin.A
    M = np.hstack([lam * np.eye(A.shape[0]) - A, a.lin.B[:, [a.lin.input_index(name)]]])
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[-1] / s[0])


@pytest.mark.parametrize("point", POINTS)
@pytest.mark.parametrize("wind", DEAD)
@pytest.mark.parametrize("frame", ["machine", "network"])
def test_the_inputs_said_to_have_no_effect_are_the_ones_with_zero_controllability(
        point: str, wind: str, frame: str) -> None:
    inputs = dataclasses.replace(pa.DashInputs(), wind_model=wind, converter_frame=frame,
                                 **{k: getattr(POINTS[point], k) for k in ("Pw", "Qw", "P", "Vt")})
    a = pa.analyse(inputs)
    assert isinstance(a, pa.Analysis)
    assert set(ih.dead_inputs(a)) == DEAD[wind]
    for name in a.measures.inputs:
        rel = _sigma_rel(a, name)
        if name in DEAD[wind]:
            assert rel < 1e-12, name                          # zero to round-off
            assert ih.relative_controllability(a)[name] < 1e-12
        else:
            assert rel > 1e-9, name                           # far from round-off
            assert ih.no_effect_note(a, name) == ""


def test_the_reasons_are_the_teaching_texts_words() -> None:
    text = _plain(texts.TEACH_SELECTION)
    assert ih.WIND_REASON[0].upper() + ih.WIND_REASON[1:] in text
    assert ih.ISLAND_REASON in text


def test_the_note_and_the_dropdown_hint_name_the_input_and_say_why() -> None:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    note = ih.no_effect_note(a, "M1")
    assert note.startswith("**M1 has no effect on the EM mode here** (its controllability is 0 "
                           "to round-off")
    assert ih.WIND_REASON in note
    assert "δ1 has no effect" in ih.no_effect_note(a, "delta1")
    hint = ih.input_hint(a)
    assert "No effect on the EM mode here: M1, δ1, Qw" in hint
    b = pa.analyse(pa.DashInputs(wind_model="constant_impedance"))
    assert isinstance(b, pa.Analysis)
    assert ih.ISLAND_REASON in ih.no_effect_note(b, "delta1")
    assert ih.no_effect_note(b, "M1") == ""
    assert "No effect on the EM mode here: δ1 " in ih.input_hint(b)
    smib = pa.analyse(pa.DashInputs(hvdc=False))
    assert isinstance(smib, pa.Analysis)
    assert ih.dead_inputs(smib) == () and "No effect" not in ih.input_hint(smib)
