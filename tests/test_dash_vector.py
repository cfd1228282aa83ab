"""The converter model under Model options: vector control in the page (analysis, inputs,
a damping run through a supplementary current, the current limit lighting the inverter) and
the facts of its teaching text, checked on the model."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from harness import harness

import owpp_model as om
from owpp_dash.content import texts
from owpp_dash.controls import panel as ct
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.pipeline.analysis import CURRENT_LIMIT_PU
from owpp_model.analysis.eigen import frequency_hz

VECTOR = "vector control (PLL, current loop)"


def test_the_teaching_text_frequencies_are_the_models() -> None:
    """TEACH_CONVERTER_MODEL: the EM mode at the light point in each converter model."""
    text = " ".join(texts.TEACH_CONVERTER_MODEL.split())
    m = re.search(r"swings at ([0-9.]+) Hz in the rotor frame, ([0-9.]+) Hz from the infinite bus "
                  r"and ([0-9.]+) Hz under vector control", text)
    assert m is not None
    for label, stated in zip(ct.FRAME_CHOICES, m.groups(), strict=True):
        a = pa.analyse(pa.DashInputs(converter_frame=ct.FRAME_CHOICES[label]))
        assert isinstance(a, pa.Analysis)
        assert float(frequency_hz(a.modes.em)) == pytest.approx(float(stated), abs=0.005)
    a = pa.analyse(pa.DashInputs(converter_frame="vector"))
    assert isinstance(a, pa.Analysis)
    assert "M2" not in a.lin.inputs and "delta2" not in a.lin.inputs         # no longer inputs
    assert {"id_sup", "iq_sup"} <= set(a.lin.inputs)
    assert "Vdc held" in text and "|Vm| held" in text


def test_vector_control_without_hvdc_is_the_sg_alone_not_an_error() -> None:
    o = pa.DashInputs(converter_frame="vector", hvdc=False).options()
    assert o.converter_control == "open_loop" and not o.hvdc
    o = pa.DashInputs(converter_frame="vector", current_limit=True).options()
    assert (o.converter_control, o.I_max) == ("vector", CURRENT_LIMIT_PU)
    assert pa.DashInputs(current_limit=True).options().I_max is None   # open loop: no limit


@pytest.fixture
def client() -> Iterator[Any]:
    with harness() as h:
        yield h.connect()


def test_the_page_runs_vector_control_and_shows_the_current_limit(client: Any) -> None:
    k = client.controls
    client.settle()
    client.set(k.frame, VECTOR)
    a = client.settle()
    assert isinstance(a, pa.Analysis) and a.inputs.converter_frame == "vector"
    assert "vector control" in k.status.content
    assert set(k.ctrl_input.options) >= {"id sup", "iq sup"} and "M2" not in k.ctrl_input.options
    client.set(k.current_limit, True)
    a = client.settle()
    assert isinstance(a, pa.Analysis) and a.options.I_max == CURRENT_LIMIT_PU
    inputs = a.inputs
    fault = pr.DisturbanceSpec(preset="custom", fault_location="pcc", fault_t=1.0,
                               fault_cycles=5.0, t_end=3.0)
    res = pr.run_simulation(a, fault, None)
    assert res.metrics["time_at_current_limit_s"] > 0
    assert np.max(res.y["I2"]) <= CURRENT_LIMIT_PU * (1 + 1e-9)
    rec = pr.RunRecord(pr.ControllerSpec(), res.t, res.y, res.status, res.message, res.metrics, {})
    arr = pr.scene_run_arrays(a, fault, rec)
    np.testing.assert_array_equal(arr["limit_inverter"] > 0.5, np.asarray(res.y["I2_limit"]) != 0)
    assert inputs.describe().endswith(f"vector control, |I2| ≤ {CURRENT_LIMIT_PU:g}")
    assert om.model.options.CURRENT_LIMIT_EXAMPLE == CURRENT_LIMIT_PU


def test_a_fault_run_under_vector_control_draws_i2_and_its_limit(client: Any) -> None:
    """The |I2| chart shows the vector-controlled inverter's current, never above the limit,
    with the limit's dotted line; the metrics table names the time at the limit."""
    k = client.controls
    client.set(k.frame, VECTOR)
    client.set(k.current_limit, True)
    client.set(k.ctrl_kind, "none")
    client.set(k.dist, pr.DISTURBANCES["fault"])
    r = client.settle()
    assert isinstance(r, pa.Analysis) and r.options.I_max == CURRENT_LIMIT_PU
    client.click(k.run_group, "Run")
    client.wait_sim("Finished")
    rec = client.session.model.runs_copy()["none"]
    h = client.views.sim_plots["I2"]
    n_kinds = len(pr.CONTROLLER_KINDS)
    assert [s["show"] for s in h.series[1 + n_kinds:]] == [True]
    np.testing.assert_array_equal(h.data[1 + n_kinds], CURRENT_LIMIT_PU)
    col = 1 + pr.CONTROLLER_KINDS.index("none")
    drawn = np.asarray(h.data[col], dtype=float)
    assert np.nanmax(drawn) <= CURRENT_LIMIT_PU * (1 + 1e-9) and np.nanmax(drawn) > 0.5
    if rec.metrics.get("time_at_current_limit_s", 0.0) > 0:   # metrics of a run that kept step
        assert (om.simulation.metrics.METRIC_LABELS["time_at_current_limit_s"][0]
                in client.views.metrics_md.content)
    client.set(k.frame, "rotor d-q frame (paper)")             # open loop: no |I2| drawn
    client.settle()
    client.click(k.run_group, "Run")
    def open_loop_run_done() -> bool:      # the runs are cleared when the model changes
        r = client.session.model.runs_copy().get("none")
        return r is not None and "I2" not in r.y and "Finished" in k.run_status.content

    client.wait_for(open_loop_run_done, timeout=60.0, what="the open-loop run")
    h = client.views.sim_plots["I2"]
    client.wait_for(lambda: np.all(np.isnan(np.asarray(h.data[col], dtype=float))),
                    what="nothing drawn for |I2|")
    assert [s["show"] for s in h.series[1 + n_kinds:]] == [False]
