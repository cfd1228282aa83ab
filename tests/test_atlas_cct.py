"""The CCT map: the study's numbers in one call, its progress and cancellation, the Atlas
tab's CCT maps and the facts its teaching text states."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from harness import harness

import owpp_model as om
from owpp_dash.content import texts
from owpp_dash.figures.base import PrebuiltFigure
from owpp_dash.pipeline import analysis as pa
from owpp_dash.views import atlas_cct as cct
from owpp_dash.views import atlas_view as av
from owpp_model.atlas import FaultSpec, transient_atlas
from owpp_model.atlas.transient_map import bisection_steps, cancellable_runs, expected_runs
from owpp_model.simulation.result import Cancelled
from owpp_model.study import StudySpec, run_study

FAULT = FaultSpec(t=0.5, t_end=3.0, dt=0.01)
"""A short study fault: keeps the library tests quick."""


def test_bisection_steps_and_the_expected_runs() -> None:
    assert bisection_steps(0.005, 0.5) == 7          # 0.5 / 2**7 = 3.9 ms <= 5 ms < 7.8 ms
    assert bisection_steps(0.005, 1.0) == 8
    assert bisection_steps(0.25, 0.5) == 1
    assert expected_runs(10, 0.005, 0.5) == 20 + 70
    assert expected_runs(10, 0.005, 0.5, searching=3) == 20 + 21


def test_the_map_equals_the_study_file_and_the_looped_runs(tmp_path) -> None:
    """transient_atlas is owpp-study's transient chunk: same CCTs and metrics as the study's
    file; its runs given in parts of 5 give the same map as in one batch per step."""
    kw = dict(x="Pw", y="P", n_x=3, n_y=2)
    tm = transient_atlas(om.SystemParams(), om.LIGHT, fault=FAULT, upper=0.4, tol=0.02,
                         controllers=("none", "lead_lag_fixed"), part=5, **kw)
    spec = StudySpec(**kw, base=om.LIGHT, controllers=("none", "lead_lag_fixed"), transient=True,
                     fault=FAULT, cct_upper=0.4, cct_tol=0.02, chunk_cells=6,
                     x_range=(float(tm.grid.x[0]), float(tm.grid.x[-1])),
                     y_range=(float(tm.grid.y[0]), float(tm.grid.y[-1])))
    ds = run_study(spec, tmp_path / "s.nc", workers=1).dataset
    np.testing.assert_array_equal(tm.cct_s, ds["cct_s"].values)
    np.testing.assert_array_equal(tm.itae_omega, ds["itae_omega"].values)
    assert (tm.cct_bound == ds["cct_bound"].values.astype(str)).all()
    for key in ("transient_stable", "swing_t_s", "cct_undecided", "post_fault_zeta_min"):
        np.testing.assert_array_equal(getattr(tm, key), ds[key].values)
    assert ds.attrs["format_version"] == 2 and "back swing" in ds.attrs["cct_definition"]
    assert ds["post_fault_zeta_min"].attrs["units"] == "1"
    assert np.isfinite(tm.cct_s[:, tm.feasible]).all() and tm.runs > 12
    whole = transient_atlas(om.SystemParams(), om.LIGHT, fault=FAULT, upper=0.4, tol=0.02,
                             controllers=("none", "lead_lag_fixed"), **kw)
    np.testing.assert_array_equal(tm.cct_s, whole.cct_s)
    np.testing.assert_array_equal(tm.peak_ddelta_deg, whole.peak_ddelta_deg)


def test_progress_reaches_the_total_and_cancel_stops_before_the_next_part() -> None:
    seen: list[tuple[int, int]] = []
    tm = transient_atlas(om.SystemParams(), om.LIGHT, fault=FAULT, upper=0.4, tol=0.02, n_x=2,
                         n_y=2, controllers=("none",), part=2, progress=lambda d, t: seen.append((d, t)))
    assert seen[-1][0] == seen[-1][1] == tm.runs
    assert all(d <= t for d, t in seen) and [d for d, _ in seen] == sorted(d for d, _ in seen)
    stop = threading.Event()
    calls: list[int] = []

    def run_many(jobs):
        calls.append(len(jobs))
        stop.set()                                   # cancel during the first part
        return [{"transient_stable": 1.0} for _ in jobs]

    runner = cancellable_runs(8, 0.02, 0.4, part=3, cancel=stop, run_many=run_many)
    with pytest.raises(Cancelled):
        runner([None] * 8)                           # type: ignore[list-item]
    assert calls == [3]                              # the second part never started
    with pytest.raises(om.atlas.AtlasError, match="whole number"):
        cancellable_runs(8, 0.02, 0.4, part=0)


def test_a_bad_search_is_a_named_error() -> None:
    with pytest.raises(ValueError, match="--cct-upper"):
        transient_atlas(om.SystemParams(), om.LIGHT, n_x=2, n_y=2, upper=5.0)
    with pytest.raises(ValueError, match="--controllers"):
        transient_atlas(om.SystemParams(), om.LIGHT, n_x=2, n_y=2, controllers=("neural_online",))


@pytest.fixture(scope="module")
def default_cct() -> Any:
    """The page's CCT map at the default point (the teaching text's "default map")."""
    inputs = pa.DashInputs()
    return cct.compute_cct(inputs, "Pw", "P", av.compute_atlas(inputs, "Pw × P").design)


def test_the_cct_teaching_text_is_true_of_the_default_map(default_cct) -> None:
    """TEACH_CCT: the fixed lead-lag lengthens the CCT over none in most squares and shortens
    it in none; the PSS allows a longer fault than the fixed lead-lag in most squares; the
    re-designed lead-lag leaves the CCT unchanged in most squares; without a controller the
    post-fault oscillation grows in almost every square; the CCT does not depend on the run's
    length (tests/test_atlas_swing.py) and every run of the map was decided."""
    text = " ".join(texts.TEACH_CCT.split())
    for claim in ("lengthens the CCT over no controller in most squares and shortens it in none",
                  "the PSS allows a longer fault than the fixed lead-lag in most squares",
                  "leaves its CCT unchanged in most squares", "bisection to 5 ms",
                  "searched up to 2 s", "Without a controller it grows in almost every square",
                  "passes its first swing and its back swing"):
        assert claim in text
    tm, f = default_cct, default_cct.feasible
    c = {n: tm.cct_s[k][f] for k, n in enumerate(tm.controllers)}
    z = {n: tm.post_fault_zeta_min[k][f] for k, n in enumerate(tm.controllers)}
    assert np.mean(c["lead_lag_fixed"] > c["none"]) > 0.5
    assert not np.any(c["lead_lag_fixed"] < c["none"])
    assert np.mean(c["pss"] > c["lead_lag_fixed"]) > 0.5
    assert np.mean(c["lead_lag_redesigned"] == c["lead_lag_fixed"]) > 0.5
    assert np.mean(z["none"] < 0) > 0.9
    assert np.nansum(tm.cct_undecided[:, f]) == 0
    for v in c.values():                      # docs/atlas.md: at 0.5 s most would sit at the bound
        assert np.mean(v[np.isfinite(v)] >= 0.5) > 0.5
    assert (cct.CCT_TOL, cct.CCT_UPPER) == (0.005, 2.0)
    root = Path(__file__).resolve().parents[1]              # the simulations the docs count
    readme, arch = (" ".join((root / d).read_text(encoding="utf-8").split())
                    for d in ("README.md", "docs/architecture.md"))
    assert f"12 × 12 grid ({tm.runs:,} simulations," in readme and f"({tm.runs:,} runs," in readme
    assert f"12 × 12 × 4 controllers, {tm.runs:,} simulations" in arch
    assert tm.fault.location == "infinite_bus" and tm.fault.t == 1.0


def test_every_cct_map_is_a_page_figure_with_units_and_bounds(default_cct) -> None:
    now = pa.DashInputs()
    neural = [label for label in cct.CCT_MAPS if "neural" in cct.CCT_MAPS[label]]
    assert len(neural) == 2 and not any(cct.has_map(default_cct, label) for label in neural)
    for label in (label for label in cct.CCT_MAPS if label not in neural):
        spec = cct.cct_figure(default_cct, label, now, x_label="Pw", y_label="P")
        PrebuiltFigure(spec)
        cells = spec["data"][0]
        values = cct.cct_values(default_cct, label)
        assert len(cells["x"]) == int(np.isfinite(values).sum())
        assert cells["marker"]["colorbar"]["title"]["text"].endswith("CCT (s)")
        if len(cct.CCT_MAPS[label]) == 1:        # sequential, 0 .. the search's bound
            assert (cells["marker"]["cmin"], cells["marker"]["cmax"]) == (0.0, 2.0)
            k = default_cct.controllers.index(cct.CCT_MAPS[label][0])
            n_upper = int((default_cct.cct_bound[k] == "upper").sum())
            assert sum(t.startswith("(at least)") for t in cells["text"]) == n_upper
            grows = default_cct.post_fault_zeta_min[k] < -1e-9          # verdict.ZETA_TOL
            assert sum(cct.GROWS in t for t in cells["text"]) == int(grows.sum())
    summary = cct.cct_summary(default_cct)
    assert "| PSS (fixed) |" in summary and "post-fault ζ_min < 0" in summary
    moved = pa.DashInputs(Pw=0.5)                # an axis: the map still holds
    assert not cct.is_stale(now, moved, "Pw", "P")
    assert cct.is_stale(now, pa.DashInputs(Qw=0.2), "Pw", "P")
    assert cct.is_stale(now, pa.DashInputs(KA=50.0), "Pw", "P")


@pytest.fixture
def client() -> Iterator[Any]:
    with harness() as h:
        yield h.connect()


def test_the_tab_computes_shows_and_stops_the_cct_map(client: Any, monkeypatch) -> None:
    """Compute: progress shown, then the chosen CCT map drawn; Stop: the run ends as stopped
    and the previous map stays."""
    small = dict(CCT_GRID_N=3)
    for k, v in small.items():
        monkeypatch.setattr(cct, k, v)
    client.settle()
    view = client.views.atlas
    client.set(view.map_choice, "CCT with the PSS (designed at ◆)")
    client.wait_for(lambda: "Compute the CCT map" in str(view.fig.figure.spec), what="the hint")
    client.click(view.cct.compute)
    client.wait_for(lambda: view.fig.figure.spec["layout"].get("meta", {}).get("map")
                    == "CCT with the PSS (designed at ◆)", timeout=120.0, what="the CCT map drawn")
    assert len(view.fig.figure.spec["data"][0]["x"]) + len(view.fig.figure.spec["data"][1]["x"]) == 9
    assert "median CCT" in view.summary.content
    assert view.cct.progress.value == pytest.approx(100.0)
    drawn = view.fig.figure.spec
    monkeypatch.setattr(cct, "CCT_GRID_N", 12)
    client.click(view.cct.compute)
    client.wait_for(lambda: "simulations" in view.cct.status.content and 0 < view.cct.progress.value
                    < 100, what="the second map running")
    client.click(view.cct.stop)
    client.wait_for(lambda: "stopped" in view.cct.status.content, timeout=30.0, what="stopped")
    assert view.fig.figure.spec == drawn
