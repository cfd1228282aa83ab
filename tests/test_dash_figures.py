"""Figure builders: valid plotly specs that carry exactly the numbers given."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from owpp_dash import figures as fg


def test_measure_bars_carry_the_values_and_validate() -> None:
    names = ("M1", "delta1", "M2", "Upss")
    vals = np.array([0.0, 1e-16, 0.05, 0.01])
    spec = fg.measure_bars(names, vals, title="t", y_title="σ", highlight="M2")
    fg.to_go(spec)
    tr = spec["data"][0]
    assert tr["y"] == [0.0, 1e-16, 0.05, 0.01]
    assert tr["customdata"] == list(names)
    # Round-off zeros are labelled as zeros, real values with their digits.
    assert tr["text"][:2] == ["0", "0"] and tr["text"][2] == "0.05"
    assert tr["marker"]["color"][2] != tr["marker"]["color"][3]
    assert "STALE" not in spec["layout"]["title"]["text"]


def test_measure_bars_stale_and_nan() -> None:
    spec = fg.measure_bars(("a", "b"), [float("nan"), 1.0], title="t", y_title="y",
                           kind="output", stale=True)
    fg.to_go(spec)
    assert spec["data"][0]["y"] == [None, 1.0]
    assert spec["data"][0]["text"][0] == "n/a"
    assert "STALE" in spec["layout"]["title"]["text"]
    assert any("STALE" in a["text"] for a in spec["layout"]["annotations"])
    json.loads(fg.PrebuiltFigure(spec).to_json())


def test_measure_bars_length_mismatch() -> None:
    with pytest.raises(ValueError, match="names"):
        fg.measure_bars(("a",), [1.0, 2.0], title="t", y_title="y")


def test_prebuilt_figure_refuses_nan() -> None:
    with pytest.raises(ValueError):
        fg.PrebuiltFigure({"data": [{"type": "bar", "y": [float("nan")]}], "layout": {}})


def test_eigen_map_highlights_the_em_pair() -> None:
    lam = np.array([0.2 + 2.5j, 0.2 - 2.5j, -20.0, -46.0])
    spec = fg.eigen_map(lam, em_index=0, state_labels=["a", "b", "c", "d"])
    fg.to_go(spec)
    em = spec["data"][1]
    assert em["x"] == [0.2, 0.2] and em["y"] == [2.5, -2.5]
    assert spec["data"][0]["x"] == [0.2, 0.2, -20.0, -46.0]
    text = " ".join(a["text"] for a in spec["layout"]["annotations"])
    assert "outside the view" in text            # the fast modes are off the default view
    zeta = -0.2 / abs(lam[0])
    assert f"{zeta * 100:.2f}" in text
    with pytest.raises(ValueError):
        fg.eigen_map(lam, em_index=7)
    with pytest.raises(ValueError):
        fg.eigen_map(lam, em_index=0, damping_lines=(1.5,))


def test_sweep_figure_masks_infeasible_points() -> None:
    x = np.linspace(0, 1, 5)
    ok = np.array([True, True, False, False, True])
    spec = fg.sweep_figure(x, {"M2": np.arange(5.0)}, {"delta": np.ones(5)},
                           np.full(5, 0.1), ok, x_title="Pw", current_x=0.5)
    fg.to_go(spec)
    assert spec["data"][0]["y"] == [0.0, 1.0, None, None, 4.0]
    assert spec["data"][2]["y"] == pytest.approx([10.0, 10.0, None, None, 10.0])
    rects = [s for s in spec["layout"]["shapes"] if s["type"] == "rect"]
    assert len(rects) == 1 and rects[0]["x0"] < 0.5 < rects[0]["x1"]
    assert any(s["type"] == "line" and s["x0"] == 0.5 for s in spec["layout"]["shapes"])
    with pytest.raises(ValueError):
        fg.sweep_figure(x, {"M2": np.arange(4.0)}, {}, np.zeros(5), ok, x_title="Pw")


def test_modes_table_marks_em_and_skips_conjugates() -> None:
    lam = np.array([0.2 + 2.5j, 0.2 - 2.5j, -20.0])
    z = -lam.real / np.abs(lam)
    md = fg.modes_table(lam, z, np.abs(lam.imag) / (2 * math.pi), ["d,w", "d,w", "Eq"],
                        em_index=0)
    rows = [r for r in md.splitlines() if r.startswith("| ") and "eigenvalue" not in r]
    assert len(rows) == 2
    assert "**EM**" in rows[0] and "0.200 ± j2.500" in rows[0]
    assert "STALE" in fg.modes_table(lam, z, z, ["a"] * 3, em_index=0, stale=True)


def test_ranking_and_metrics_tables() -> None:
    md = fg.ranking_table([("M2", "delta"), ("Upss", "Pe")], np.array([0.5, 0.1]),
                          np.array([1.0, 2.0]), np.array([10.0, -20.0]), top=1)
    assert "M2 → delta" in md and "Upss" not in md
    mt = fg.metrics_table({"none": {"status": "pole_slip", "itae": float("nan")},
                           "lead-lag": {"status": "ok", "itae": 0.25,
                                        "settling": float("inf")}},
                          {"itae": "pu·s²", "settling": "s"})
    assert "itae (pu·s²)" in mt and "0.25" in mt and "∞" in mt and "pole_slip" in mt
    assert fg.metrics_table({}, {}).startswith("_No")


def test_align_runs_resamples_and_leaves_gaps_after_the_end() -> None:
    grid = np.linspace(0, 10, 11)
    out = fg.align_runs({"a": (np.array([0.0, 10.0]), np.array([0.0, 10.0])),
                         "b": (np.array([0.0, 4.0]), np.array([1.0, 1.0])),
                         "c": (np.zeros(0), np.zeros(0))}, grid)
    np.testing.assert_allclose(out[1], grid)
    assert np.all(out[2][:5] == 1.0) and np.all(np.isnan(out[2][5:]))
    assert np.all(np.isnan(out[3]))
    with pytest.raises(ValueError):
        fg.align_runs({"a": (np.zeros(3), np.zeros(2))}, grid)


def test_time_series_and_empty_figures_validate() -> None:
    fg.to_go(fg.time_series_figure("δ", "deg", {"none": (np.arange(3.0), np.ones(3))},
                                   {"none": "#000000"}))
    fg.to_go(fg.empty_figure("x", "nothing yet"))
    fg.to_go(fg.operating_point_table and fg.empty_figure("y", "z"))
    assert "| Pe | 0.5 pu |" in fg.operating_point_table({"Pe": 0.5}, {"Pe": "pu"})
