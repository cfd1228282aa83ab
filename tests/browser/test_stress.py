"""Stress in a real browser: a burst of slider key presses without pauses.

The logic of latest-wins under 1,000 random changes of every control is tested
in-process (``tests/test_dash_session.py``), where it takes a second. What only
a browser shows is that viser's client, its throttled sender and the page keep
up with a burst of key presses on a slider: afterwards the page draws the bars
of the slider's final value (read back from the page, evaluated here), no
JavaScript error occurred and the server logged no traceback.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from owpp_dash import pipeline as pl

_spec = importlib.util.spec_from_file_location("owpp_dash_browser_helpers",
                                               Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)
open_dashboard = _helpers.open_dashboard
assert_no_page_errors = _helpers.assert_no_page_errors
slider = _helpers.slider
slider_value = _helpers.slider_value
wait_plot = _helpers.wait_plot

pytestmark = [pytest.mark.browser, pytest.mark.slow]

N_PRESSES = 40
KEYS = ["ArrowRight", "ArrowLeft", "ArrowRight", "PageUp", "PageDown", "ArrowLeft"]


def test_a_burst_of_key_presses_ends_with_the_bars_of_the_final_value(
        browser: Any, dash_server: Any) -> None:
    rng = random.Random(7)
    log_start = len(dash_server.output)
    page = open_dashboard(browser, dash_server.url, width=1280, height=800)
    try:
        thumb = slider(page, "Qw wind Q (pu)")
        thumb.focus()
        for _ in range(N_PRESSES):
            page.keyboard.press(rng.choice(KEYS))
        qw = slider_value(page, "Qw wind Q (pu)")
        final = wait_plot(page, "ctrl_bars", f"Math.abs(m.inputs.Qw - ({qw})) < 1e-9",
                          timeout=30)
        expected = pl.analyse(dataclasses.replace(pl.DashInputs(), Qw=qw))
        if isinstance(expected, pl.Analysis):
            assert final["meta"]["stale"] is False
            np.testing.assert_allclose(final["y"], expected.measures.controllability,
                                       rtol=1e-9, atol=1e-15)
        else:
            assert final["meta"]["stale"] is True
        assert_no_page_errors(page)
    finally:
        page.close()
    assert dash_server.alive()
    log = "\n".join(dash_server.output[log_start:])
    assert "Traceback" not in log, log[-4000:]
