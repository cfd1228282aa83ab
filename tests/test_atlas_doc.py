"""docs/reproduction.md, claim 3 over the operating range: the atlas tables equal the model's,
and every statement of the text is checked on the maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model.atlas.verdict import POINTS, atlas_verdict, verdict_tables
from owpp_model.params import I_EQ

DOC = Path(__file__).resolve().parents[1] / "docs" / "reproduction.md"


@pytest.fixture(scope="module")
def verdict():
    return atlas_verdict()


@pytest.fixture(scope="module")
def text() -> str:
    return DOC.read_text(encoding="utf-8")


@pytest.mark.parametrize("key", ["ss", "gain", "cct"])
def test_the_doc_tables_are_the_models(verdict, text, key) -> None:
    cols, rows = marked_table(text, f"<!-- atlas:{key} -->")
    mcols, mrows = verdict_tables(verdict)[key]
    assert tuple(cols) == mcols
    assert [tuple(r) for r in rows] == mrows


def _z(m, name):
    return m.zeta_min[list(m.controllers).index(name)]


def _c(tm, name):
    return tm.cct_s[list(tm.controllers).index(name)][tm.feasible]


def test_the_small_signal_statements(verdict, text) -> None:
    prose = " ".join(text.split())
    assert "the EM mode is unstable in every cell but one" in prose
    for name, m in verdict.small_signal.items():
        f = m.feasible
        none = _z(m, "none")[f]
        assert np.sum(none >= 0) == 1 and np.max(none) <= 1e-9          # undamped, not damped
        X, Y = np.meshgrid(m.grid.x, m.grid.y, indexing="ij")
        k = np.flatnonzero(none >= 0)[0]
        assert (X[f][k], Y[f][k]) == (0.0, 0.0)
        fixed, rd, pss = _z(m, "lead_lag_fixed")[f], _z(m, "lead_lag_redesigned")[f], _z(m, "pss")[f]
        assert np.mean(fixed >= 0.1) < 0.5 < 0.8 < np.nanmean(rd >= 0.1)  # under a half, over 4/5
        weak = fixed < 0.1                                                 # lower wind and loading
        assert np.median(X[f][weak]) < POINTS[name].Pw and np.median(Y[f][weak]) < POINTS[name].P
        assert np.nanmax(rd - fixed) > 0 and np.nanmin(rd - fixed) < 0     # a target, not a max
        near = np.mean(pss >= rd - 0.01)
        assert near > (1 / 3 if name == "light" else 1 / 2)
    assert "over a third (light) to a half (heavy)" in prose


def test_the_pss_is_weak_only_where_the_generator_carries_almost_no_load(verdict) -> None:
    for name, bound in (("light", 0.10), ("heavy", 0.02)):
        m = verdict.small_signal[name]
        _, Y = np.meshgrid(m.grid.x, m.grid.y, indexing="ij")
        bad = m.feasible & (_z(m, "pss") < 0)
        assert bad.any() and np.max(Y[bad]) <= bound + 0.005
    # the exciter's torque lever: dPe/dE'q at P = 0.02 under a fifth of its value at P = 0.4
    k2 = {}
    for P in (0.02, 0.4):
        lin = om.linearize(om.solve_operating_point(om.SystemParams(), om.OperatingConditions(
            P=P, Vt=1.0, Pw=0.9, Qw=0.1)))
        k2[P] = abs(lin.C[lin.outputs.index("Pe"), I_EQ])
    assert k2[0.02] < 0.2 * k2[0.4]


def test_the_cct_statements(verdict, text) -> None:
    prose = " ".join(text.split())
    assert "re-designing the lead-lag leaves its median CCT unchanged to 5 ms" in prose
    for tm in verdict.cct.values():
        none, fixed, rd, pss = (_c(tm, n) for n in ("none", "lead_lag_fixed", "lead_lag_redesigned",
                                                     "pss"))
        for ctrl in (fixed, rd, pss):
            assert np.mean(ctrl > none) > 0.5                      # lengthens in most cells
        assert not np.any(fixed < none)                            # never shortens
        assert abs(np.nanmedian(rd) - np.median(fixed)) <= 0.005           # as the table: finite cells
        assert np.mean(rd > fixed) < 0.3
    assert "allows a shorter fault than the fixed lead-lag in 85.0 % (light)" in prose
    for tm in verdict.cct.values():
        neural, fixed = _c(tm, "neural"), _c(tm, "lead_lag_fixed")
        ok = np.isfinite(neural) & np.isfinite(fixed)
        assert np.mean(neural[ok] < fixed[ok]) > 0.6 and np.mean(neural[ok] > fixed[ok]) < 0.01
    light, heavy = verdict.cct["light"], verdict.cct["heavy"]
    med = {n: np.nanmedian(_c(light, n)) for n in ("none", "neural", "lead_lag_fixed")}
    assert abs(med["neural"] - med["none"]) < abs(med["neural"] - med["lead_lag_fixed"])
    assert np.mean(_c(light, "pss") > _c(light, "lead_lag_fixed")) > 0.5
    assert np.mean(_c(heavy, "pss") < _c(heavy, "lead_lag_fixed")) > np.mean(
        _c(heavy, "pss") > _c(heavy, "lead_lag_fixed"))
