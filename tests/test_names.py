"""The display names and the one pair notation (owpp_dash.content.names) and their use in the texts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import owpp_model as om
from owpp_dash import figures as fg
from owpp_dash.content import names
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views import control_view as cv


@pytest.fixture(scope="module")
def analysis() -> pa.Analysis:
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    return a


def test_every_state_input_and_output_of_the_model_has_a_display_name_and_unit(analysis) -> None:
    keys = {*analysis.modes.states, *analysis.lin.inputs, *analysis.lin.outputs, *om.CONTROL_INPUTS}
    assert len({v[0] for v in names.SIGNALS.values()}) == len(names.SIGNALS)     # unique
    for k in keys:
        assert k in names.SIGNALS, k
        assert names.key(names.display(k)) == k
    shown = {k: names.display(k) for k in ("delta", "omega", "Eq_prime", "delta2", "Phvdc", "Qhvdc")}
    assert shown == {"delta": "δ", "omega": "Δω", "Eq_prime": "E'q", "delta2": "δ2",
                     "Phvdc": "P HVDC", "Qhvdc": "Q HVDC"}
    assert names.unit("delta2") == "rad" and names.unit("M2") == "pu"
    assert names.label("delta") == "δ (rad)" and names.label("delta", "deg") == "δ (deg)"
    with pytest.raises(KeyError):
        names.key("not a signal")


def test_the_pair_notation_is_input_then_output() -> None:
    assert names.pair("M2", "delta") == "M2 → δ"
    assert names.pair("delta2", "Phvdc") == "δ2 → P HVDC"
    spec = pr.ControllerSpec(kind="lead-lag", input="M2", output="delta")
    assert spec.label() == "lead-lag M2 → δ"
    assert pr.ControllerSpec(kind="PSS", input="Upss", output="omega").label() == "PSS Upss → Δω"
    assert "delta" not in pr.ControllerSpec(kind="neural", input="delta2", output="delta").label()


def test_the_ranking_table_shows_every_pair_in_the_notation(analysis) -> None:
    r = analysis.ranking
    md = fg.ranking_table(r.pairs, r.joint, r.residue_abs, r.residue_deg)
    rows = [line for line in md.splitlines()[2:] if line.startswith("| ")]
    assert len(rows) == len(r.pairs) == 63
    assert "Phvdc" not in md and "delta" not in md and "P HVDC" in md
    assert len(fg.ranking_table(r.pairs, r.joint, r.residue_abs, r.residue_deg,
                                top=5).splitlines()) == 2 + 5


def test_dominant_labels_use_display_names(analysis) -> None:
    m = analysis.modes
    dom = names.dominant_labels(m.states, m.participation)
    raw = pa.dominant_labels(m)
    assert len(dom) == len(raw)
    for d, r in zip(dom, raw, strict=True):       # "delta 0.48, omega 0.48" -> "δ 0.48, Δω 0.48"
        parts = [p.rsplit(" ", 1) for p in r.split(", ")]
        assert d == ", ".join(f"{names.display(n)} {v}" for n, v in parts)
    assert any("E'q" in d for d in dom) and not any("Eq_prime" in d for d in dom)


def _run(status: str, t_last: float) -> pr.RunRecord:
    t = np.linspace(0.0, t_last, 50)
    return pr.RunRecord(pr.ControllerSpec(), t, {"omega": np.zeros_like(t)}, status, "", {}, {})


def test_the_charts_end_where_the_data_ends() -> None:
    assert cv.data_end({"none": _run("pole_slip", 8.8)}, 20.0) == pytest.approx(8.8)
    assert cv.data_end({"none": _run("pole_slip", 3.0), "PSS": _run("ok", 300.0)},
                       300.0) == 300.0
    assert cv.data_end({"none": _run("pole_slip", 3.0), "PSS": _run("running", 1.0)},
                       300.0) == 300.0                       # still streaming: the request
    assert cv.data_end({"none": _run("ok", 20.0 * (1 - 1e-12))}, 20.0) == 20.0
    assert cv.data_end({}, 20.0) == 20.0


def test_the_stale_note_names_the_runs_setting_and_what_changed() -> None:
    a = pa.DashInputs()
    assert cv.stale_note(a, a) == "" and cv.stale_note(None, a) == ""
    b = dataclasses.replace(a, Pw=0.8, KA=50.0)
    note = cv.stale_note(a, b)
    assert note.startswith(f"STALE: computed at {a.describe()}")
    assert f"Pw {a.Pw:.4g} → 0.8" in note and f"KA {a.KA:.4g} → 50" in note
    assert "Qw" not in note.split("changed since:")[1]
    assert cv.stale_note(a, b, changes=False) == f"STALE: computed at {a.describe()}"


def test_a_refused_pair_is_named_by_display_names() -> None:
    a = pa.analyse(dataclasses.replace(pa.DashInputs(), hvdc=False))
    assert isinstance(a, pa.Analysis)
    with pytest.raises(ValueError, match="the control input δ2 does not exist") as exc:
        pr.make_controller(pr.ControllerSpec(kind="lead-lag", input="delta2", output="delta"), a)
    assert "delta" not in str(exc.value) and "Upss" in str(exc.value)
    with pytest.raises(ValueError, match="the output P HVDC does not exist") as exc:
        pr.make_controller(pr.ControllerSpec(kind="lead-lag", input="Upss", output="Phvdc"), a)
    assert "'" not in str(exc.value)
