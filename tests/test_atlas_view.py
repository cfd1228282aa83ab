"""The Atlas tab: the map of each controller around the operating point, and its text's facts."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from harness import harness

import owpp_model as om
from owpp_dash.content import texts
from owpp_dash.controls.number_input import NumberInputError
from owpp_dash.figures.atlas import ATLAS_MAPS, map_values, share_above
from owpp_dash.figures.base import PrebuiltFigure, to_go
from owpp_dash.pipeline import analysis as pa
from owpp_dash.views import atlas_view as av


@pytest.fixture(scope="module")
def light_map() -> Any:
    return av.compute_atlas(pa.DashInputs(), "Pw × P")


def test_every_map_is_a_valid_page_figure_marking_the_point_and_the_limits(light_map) -> None:
    for label in ATLAS_MAPS:
        spec = av.figure_of(light_map, label, pa.DashInputs())
        PrebuiltFigure(spec)                                   # the page's plotly bundle draws it
        to_go(spec)
        cells, infeasible, here, _home = spec["data"]
        values = map_values(light_map.zeta_min, light_map.controllers, label)
        assert len(cells["x"]) == int(np.isfinite(values).sum())
        assert len(infeasible["x"]) == int((~np.isfinite(values)).sum())
        n_bad = sum(t.startswith("infeasible: ") for t in infeasible["text"])
        assert n_bad == int((~light_map.feasible).sum()) > 0       # each names its limit
        assert all(t.startswith(("infeasible: ", "no value: ")) for t in infeasible["text"])
        assert (here["x"][0], here["y"][0]) == (om.LIGHT.Pw, om.LIGHT.P)
        assert spec["layout"]["xaxis"]["title"]["text"] == "Pw wind P (pu)"


def test_the_teaching_text_is_true_of_the_default_map(light_map) -> None:
    """TEACH_ATLAS: at the ◆ both lead-lags coincide; the re-designed one reaches ζ_min ≥ 0.1
    in more squares; without a controller ζ_min is nowhere above 0."""
    assert "re-designed one reaches ζ_min ≥ 0.1 in more squares" in " ".join(texts.TEACH_ATLAS.split())
    m, c = light_map, list(light_map.controllers)
    fixed, redesigned = m.zeta_min[c.index("lead_lag_fixed")], m.zeta_min[c.index("lead_lag_redesigned")]
    assert share_above(redesigned, 0.1) > share_above(fixed, 0.1)
    assert np.nanmax(m.zeta_min[c.index("none")]) <= 1e-9
    i = int(np.argmin(np.abs(m.grid.x - om.LIGHT.Pw)))
    j = int(np.argmin(np.abs(m.grid.y - om.LIGHT.P)))
    if np.isclose(m.grid.x[i], om.LIGHT.Pw) and np.isclose(m.grid.y[j], om.LIGHT.P):
        assert fixed[i, j] == pytest.approx(redesigned[i, j], abs=1e-9)
    assert m.design.conditions == om.LIGHT                     # the ◆ is the point computed for


def test_a_typed_cell_is_two_numbers_or_a_sentence() -> None:
    assert av.parse_cell("0.9, 0.3") == (0.9, 0.3) and av.parse_cell("1e-1 0.2") == (0.1, 0.2)
    for bad in ("0.9", "a, b", "1, 2, 3"):
        with pytest.raises(NumberInputError, match="Move to cell|number"):
            av.parse_cell(bad)


@pytest.fixture
def client() -> Iterator[Any]:
    with harness() as h:
        yield h.connect()


def test_the_tab_follows_the_point_and_a_cell_moves_the_sliders(client: Any) -> None:
    a = client.settle()
    assert isinstance(a, pa.Analysis)
    view = client.views.atlas
    client.wait_for(lambda: isinstance(view.fig.figure, PrebuiltFigure)
                    and view.fig.figure.spec["layout"].get("meta", {}).get("id") == "atlas",
                    timeout=60.0, what="the atlas drawn")
    client.wait_for(lambda: "| lead-lag (re-designed per cell) |" in view.summary.content,
                    what="the summary table")
    client.set(view.cell, "0.5, 0.3")
    k = client.controls
    client.wait_for(lambda: k.sliders["Pw"].value == 0.5 and k.sliders["P"].value == 0.3,
                    what="the sliders moved to the cell")
    a2 = client.settle()
    assert isinstance(a2, pa.Analysis) and (a2.inputs.Pw, a2.inputs.P) == (0.5, 0.3)
    client.wait_for(lambda: view.fig.figure.spec["data"][2]["x"] == [0.5],
                    timeout=60.0, what="the map re-centred with the star at the new point")
    client.set(view.cell, "9, 0.3")                            # outside the Pw slider
    client.wait_for(lambda: "outside its slider's range" in view.status.content,
                    what="the refusal")
    assert k.sliders["Pw"].value == 0.5
