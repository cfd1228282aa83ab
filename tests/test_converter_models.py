"""docs/reproduction.md, "What the converter model changes": the table is the model's and the
paragraph's statements hold on it."""

from __future__ import annotations

from pathlib import Path

import pytest
from doc_tables import marked_table

from owpp_model.analysis.eigen import damping_ratio, frequency_hz
from owpp_model.paper.converter_table import converter_rows, converter_table

DOC = Path(__file__).resolve().parents[1] / "docs" / "reproduction.md"


@pytest.fixture(scope="module")
def rows():
    return converter_rows()


def test_the_doc_table_is_the_models(rows) -> None:
    cols, doc_rows = marked_table(DOC.read_text(encoding="utf-8"), "<!-- converters:table -->")
    mcols, mrows = converter_table(rows)
    assert tuple(cols) == mcols and [tuple(r) for r in doc_rows] == mrows


def test_the_paragraph(rows) -> None:
    text = " ".join(DOC.read_text(encoding="utf-8").split())
    assert "0.35–0.55 Hz in the rotor frame, 0.71–0.88 Hz from the infinite bus, 0.60–0.62 Hz" in text
    assert "it has almost nothing to release (σ_min 0.0006)" in text
    f = {m: [float(frequency_hz(r.em)) for r in rows if r.model == m] for m in
         ("rotor frame (paper)", "infinite-bus frame", "vector control")}
    for m, (lo, hi) in zip(f, ((0.35, 0.55), (0.71, 0.88), (0.60, 0.62)), strict=True):
        assert lo - 0.005 <= min(f[m]) and max(f[m]) <= hi + 0.005, m
    assert max(max(v) for v in f.values()) > 2 * min(min(v) for v in f.values())
    for r in rows:
        z = float(damping_ratio(r.em))
        assert (z > 0) == (r.model == "infinite-bus frame"), (r.model, r.point, z)
        if r.model == "rotor frame (paper)" and r.dc_link == "paper":
            assert r.controllability[0][0] == "delta2"           # the paper's frame: δ2 first
        if r.model == "vector control":
            names = [i for i, _ in r.controllability]
            assert "M2" not in names and "delta2" not in names
            # the DC link's energy: Vdc_sup first with the paper's Cdc, Pw with the base admittance
            assert names[0] == ("Vdc_sup" if r.dc_link == "paper" else "Pw"), (r.dc_link, names)
            ctrl = dict(r.controllability)
            if r.dc_link != "paper":
                assert ctrl["Vdc_sup"] < 0.05 * ctrl["Pw"]                    # 0.0006 vs 0.016
                assert f"{ctrl['Vdc_sup']:.1g}" == "0.0006"                   # the paragraph's
    for point in ("light", "heavy"):                             # Cdc leaves it unchanged
        vec = [r.em for r in rows if r.model == "vector control" and r.point == point]
        assert abs(vec[0] - vec[1]) < 1e-6
        for model in ("rotor frame (paper)", "infinite-bus frame"):       # but moves these
            ol = [r.em for r in rows if r.model == model and r.point == point]
            assert abs(ol[0] - ol[1]) > 0.1
