"""Stress: 1,000 random control changes, extreme and infeasible values included.

The changes are sent through the real page (keyboard on the sliders, clicks on
checkboxes, dropdowns and buttons, typed numbers) as fast as the browser and
the server take them, in a bounded loop on loopback. Afterwards:

* no exception escaped in the server (nothing it printed during the test is a
  traceback, not even one a worker caught and logged) and it still serves (a
  new page loads and computes);
* what the page finally shows belongs to the final inputs: the controls are
  read back from the page, the model is evaluated for them in this process,
  and the bars (or the infeasibility message) must be exactly that.

One constraint is the browser's, not the server's: viser's client sends GUI
updates through one throttled slot (50 ms) shared by *all* controls of the
panel, so a change to control B within 50 ms of a change to control A is
replaced by the next change and never reaches the server (viser 1.1.1). The
loop therefore leaves 60 ms between changes of *different* controls; changes
of the same control follow each other without pause (the throttle keeps the
latest of those, which is correct).
"""

from __future__ import annotations

import importlib.util
import math
import random
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from owpp_dash import app as dash_app
from owpp_dash import pipeline as pl

# The helpers live in this directory's conftest.py; load it under its own name so
# that a tests/conftest.py elsewhere can never shadow it.
_spec = importlib.util.spec_from_file_location("owpp_dash_browser_helpers",
                                               Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)
SLIDER_LABELS_JS = _helpers.SLIDER_LABELS_JS
open_dashboard = _helpers.open_dashboard
open_folder = _helpers.open_folder
page_text = _helpers.page_text
read_plot = _helpers.read_plot
wait_plot = _helpers.wait_plot

pytestmark = [pytest.mark.browser, pytest.mark.slow]

N_CHANGES = 1000
SAME_CONTROL_GAP = 0.0
OTHER_CONTROL_GAP = 0.06

SLIDERS = [v[0] for v in dash_app.SLIDERS.values()]
DROPDOWNS = {
    "Converter angles": tuple(dash_app.FRAME_CHOICES),
    "Inverter target": tuple(dash_app.TARGET_CHOICES),
    "Wind farm model": tuple(dash_app.WIND_CHOICES),
    "Measure": tuple(dash_app.MEASURE_CHOICES),
    "Sweep over": tuple(dash_app.SWEEP_CHOICES),
    "Controller": pl.CONTROLLER_KINDS,
    "Input (actuator)": None,     # options depend on the model: read from the page
    "Output (measured)": None,
}
NUMBERS = {
    "KA exciter gain (pu)": ["-5", "0", "1", "140", "5000", "1000000", "0.000001", "60"],
    "D damping (pu)": ["-1", "0", "2", "50", "100000", "0.5"],
    "X3 line reactance (pu)": ["-0.6", "0", "0.000001", "0.3", "0.6", "5", "1000"],
}
SLIDER_KEYS = ["ArrowRight", "ArrowLeft", "ArrowRight", "ArrowLeft", "PageUp", "PageDown",
               "Home", "End"]


def _read_inputs(page: Any) -> tuple[pl.DashInputs, dict[str, str]]:
    """The controls as the page shows them, as the pipeline's input record."""
    labels = page.evaluate(SLIDER_LABELS_JS)
    sliders = page.get_by_role("slider")
    val = {lab: float(sliders.nth(i).get_attribute("aria-valuenow"))
           for i, lab in enumerate(labels) if lab in SLIDERS}
    drop = {lab: page.get_by_label(lab, exact=True).input_value() for lab in DROPDOWNS}
    num = {lab: page.get_by_label(lab, exact=True).input_value() for lab in NUMBERS}
    hvdc = page.get_by_label("HVDC link + wind farm", exact=True).is_checked()
    keys = {v[0]: k for k, v in dash_app.SLIDERS.items()}
    inp = pl.DashInputs(
        **{keys[lab]: v for lab, v in val.items()}, hvdc=hvdc,
        converter_frame=dash_app.FRAME_CHOICES[drop["Converter angles"]],
        inverter_target=dash_app.TARGET_CHOICES[drop["Inverter target"]],
        wind_model=dash_app.WIND_CHOICES[drop["Wind farm model"]],
        KA=float(num["KA exciter gain (pu)"]), D=float(num["D damping (pu)"]),
        X3=float(num["X3 line reactance (pu)"]))
    return inp, drop


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-9 * max(1, abs(a))


def test_thousand_random_changes(browser: Any, dash_server: Any) -> None:
    rng = random.Random(20240613)
    log_start = len(dash_server.output)   # other tests share the server and its log
    page = open_dashboard(browser, dash_server.url)
    open_folder(page, "Advanced parameters")
    labels = page.evaluate(SLIDER_LABELS_JS)
    sliders = page.get_by_role("slider")
    slider_of = {lab: sliders.nth(i) for i, lab in enumerate(labels) if lab in SLIDERS}
    kinds = (["slider"] * 55 + ["dropdown"] * 14 + ["number"] * 16 + ["checkbox"] * 4
             + ["preset"] * 5 + ["run"] * 3 + ["stop"] * 3)
    last_control: str | None = None
    last_time = 0.0
    t_start = time.perf_counter()
    done = 0
    for _ in range(N_CHANGES):
        kind = rng.choice(kinds)
        if kind == "slider":
            control = rng.choice(SLIDERS)
        elif kind == "dropdown":
            control = rng.choice(list(DROPDOWNS))
        elif kind == "number":
            control = rng.choice(list(NUMBERS))
        else:
            control = kind
        gap = SAME_CONTROL_GAP if control == last_control else OTHER_CONTROL_GAP
        wait = last_time + gap - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        if kind == "slider":
            s = slider_of[control]
            if control != last_control:
                s.focus()
            page.keyboard.press(rng.choice(SLIDER_KEYS))
        elif kind == "dropdown":
            box = page.get_by_label(control, exact=True)
            box.click()
            options = page.get_by_role("option").all_inner_texts()
            assert options, f"dropdown {control!r} offers nothing"
            page.get_by_role("option", name=rng.choice(options), exact=True).click()
        elif kind == "number":
            box = page.get_by_label(control, exact=True)
            box.fill(rng.choice(NUMBERS[control]))
        elif kind == "checkbox":
            page.get_by_label("HVDC link + wind farm", exact=True).click()
        elif kind == "preset":
            page.get_by_role("button", name=rng.choice(["light", "heavy"]), exact=True).click()
        elif kind == "run":
            page.get_by_role("button", name=rng.choice(["Run", "Compare all 3"]),
                             exact=True).click()
        else:
            page.get_by_role("button", name="Stop", exact=True).click()
        last_control = control
        last_time = time.perf_counter()
        done += 1
    elapsed = time.perf_counter() - t_start
    assert done == N_CHANGES
    print(f"{N_CHANGES} changes in {elapsed:.1f} s ({N_CHANGES / elapsed:.0f} per s)")

    # Let the last change travel and every worker finish.
    page.keyboard.press("Escape")
    time.sleep(2.0)
    inputs, drop = _read_inputs(page)
    expected = pl.analyse(inputs)
    want = {k: getattr(inputs, k) for k in ("Pw", "Qw", "P", "Vt", "KA", "D", "X3")}
    cond = " && ".join(f"Math.abs(m.inputs.{k} - ({v!r})) <= 1e-9 * Math.max(1, Math.abs({v!r}))"
                       for k, v in want.items())
    cond += f" && m.inputs.hvdc === {str(inputs.hvdc).lower()}"
    cond += f" && m.inputs.converter_frame === {inputs.converter_frame!r}"
    cond += f" && m.inputs.inverter_target === {inputs.inverter_target!r}"
    cond += f" && m.inputs.wind_model === {inputs.wind_model!r}"
    final = wait_plot(page, "ctrl_bars", cond, timeout=30)
    shown = final["meta"]["inputs"]
    for k, v in want.items():
        assert _same(float(shown[k]), float(v)), (k, shown[k], v)
    text = page_text(page)
    if isinstance(expected, pl.Infeasible):
        assert final["meta"]["stale"] is True
        assert "Infeasible setting" in text
        assert expected.message.split(":")[0][:40] in text
    else:
        assert final["meta"]["stale"] is False
        assert "Infeasible setting" not in text
        kind = dash_app.MEASURE_CHOICES[drop["Measure"]]
        _, cv, _, _, _, _ = pl.bar_values(expected, kind,
                                         pair_input=drop["Input (actuator)"],
                                         pair_output=drop["Output (measured)"])
        assert final["meta"]["kind"] == kind
        np.testing.assert_allclose(final["y"], cv, rtol=1e-9, atol=1e-15)

    # Nothing escaped, and the server still answers: a new browser computes.
    assert dash_server.alive()
    log = "\n".join(dash_server.output[log_start:])
    assert "Traceback" not in log, log[-4000:]
    fresh = open_dashboard(browser, dash_server.url)
    try:
        d = read_plot(fresh, "ctrl_bars")
        assert d is not None and d["meta"]["stale"] is False
    finally:
        fresh.close()
        page.close()
