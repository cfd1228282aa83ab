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
    fixed = m.zeta_min[m.controllers.index("lead_lag_fixed")][m.feasible]
    reached = m.redesign_reached[m.feasible]
    assert (f"reaches ζ ≥ 0.1 at only {_pct(np.mean(fixed >= 0.1))} of the cells; re-designed at "
            f"every cell it reaches the target at {_pct(np.mean(reached))}") in text
    assert f"without the delay the re-design reaches the target at {_pct(_reached_without_delay(m))}" \
        in text


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _reached_without_delay(m) -> float:
    """Share of the feasible cells where the map's re-design, on the sampled loop without the
    measurement delay, reaches its target."""
    from owpp_model.atlas.grid import solve_cells
    from owpp_model.atlas.loop import loop_modes, plant_pairs
    from owpp_model.atlas.redesign import redesign_lead_lag
    from owpp_model.model.options import ModelOptions

    p, o, d = om.SystemParams(), ModelOptions(), m.design
    conds = [c for c, ok in zip(m.grid.conditions(), m.feasible.ravel(), strict=True) if ok]
    st = solve_cells(p, o, conds)
    plant = plant_pairs(p, o, st.x0, st.u0, [(d.input, d.output)])
    b, c, dd = plant.pairs[(d.input, d.output)]
    assert d.lead_lag.Td > 0
    rd = redesign_lead_lag(plant.A, b, c, dd, loop_modes(plant.A), d.zeta, d.Tw, Ts=d.Ts, Td=0.0)
    return float(np.mean(rd.reached))


def test_the_cct_map_counts_of_the_performance_section() -> None:
    """docs/atlas.md, "The CCT map": the simulations of the 10 × 10 and 40 × 40 default transient
    studies of none, the PSS and the fixed lead-lag, and the pairs that survive the 0.5 s bound
    (transient_atlas is the study's chunk computation: tests/test_atlas_cct.py)."""
    from owpp_model.atlas import transient_atlas

    text = " ".join(DOC.read_text(encoding="utf-8").split())
    ctrls = ("none", "pss", "lead_lag_fixed")
    small = transient_atlas(om.SystemParams(), om.LIGHT, n_x=10, n_y=10, controllers=ctrls)
    assert (small.upper, small.tol) == (0.5, 0.005) and int(small.feasible.sum()) == 98
    assert f"| 100 (98) | {small.runs:,} |" in text
    big = transient_atlas(om.SystemParams(), om.LIGHT, n_x=40, n_y=40, controllers=ctrls)
    assert f"| 1,600 (1,577) | {big.runs:,} | **" in text
    upper = {c: int((big.cct_bound[k] == "upper").sum()) for k, c in enumerate(ctrls)}
    assert (f"{upper['none']:,} of the 1,577 feasible cells survive the 0.5 s upper bound without "
            f"a controller, {upper['pss']:,} with the PSS and {upper['lead_lag_fixed']:,} with the "
            "fixed lead-lag") in text
    assert f"in the default map {sum(upper.values()):,} of the 4,731 pairs survive 0.5 s" in text
    assert np.nansum(big.cct_undecided[:, big.feasible]) == 0
