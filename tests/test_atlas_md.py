"""docs/atlas.md, "What the default map says": its table and sentences, checked on the model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model.atlas import small_signal_atlas

DOC = Path(__file__).resolve().parents[1] / "docs" / "atlas.md"


def _num(v: float) -> str:
    s = f"{v:.3f}"
    return s.replace("-", "−") if not s.startswith("-0.000") else "0.000"


@pytest.fixture(scope="module")
def light():
    return small_signal_atlas(om.SystemParams(), om.LIGHT, n_x=40, n_y=40)


def test_the_default_map_table_is_the_models(light) -> None:
    text = DOC.read_text(encoding="utf-8")
    _, rows = marked_table(text, "## What the default map says")
    m = light
    assert len(rows) == len(m.controllers)
    for row, (k, name) in zip(rows, enumerate(m.controllers), strict=True):
        v = m.zeta_min[k][m.feasible]
        v = v[np.isfinite(v)]
        assert row == [name, str(v.size), f"{100 * np.mean(v > 0):.1f} %",
                       f"{100 * np.mean(v >= 0.1):.1f} %", _num(np.median(v)), _num(np.min(v))]


def test_the_default_map_sentences(light) -> None:
    text = " ".join(DOC.read_text(encoding="utf-8").split())
    m = light
    assert "1,600 cells, 1,577 feasible; the 23 others pass the inverter's modulation limit" in text
    assert m.feasible.size == 1600 and int(m.feasible.sum()) == 1577
    assert set(m.limit[~m.feasible]) == {"M2_range"}
    pss = m.zeta_min[m.controllers.index("pss")][m.feasible]
    assert "loses stability at one cell in eight" in text
    assert np.mean(pss < 0) == pytest.approx(1 / 8, abs=0.01)
    none = m.zeta_min[m.controllers.index("none")]
    assert abs(none[0, 0]) < 1e-9 and m.grid.x[0] == 0.0 and m.grid.y[0] == 0.0   # on the axis
    assert not np.isfinite(m.zeta_min[m.controllers.index("lead_lag_redesigned")][0, 0])
