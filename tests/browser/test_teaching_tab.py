"""What the browser draws on the *Mode & controller* tab: the compass arrows and the locus marks.

The numbers behind the tab are tested in-process (tests/test_teaching_views.py);
here only what plotly actually drew: one arrow per state on the polar plot at
the mode shape's angles, and the design (1×) mark of the root locus at the
lead-lag's closed-loop EM eigenvalue.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import owpp_model as om
from owpp_dash.pipeline import analysis as pa
from owpp_model.analysis.mode_shape import mode_shape

_spec = importlib.util.spec_from_file_location("owpp_dash_browser_helpers_teaching",
                                               Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)

pytestmark = pytest.mark.browser

DRAWN_JS = f"""(id) => {{
  const el = ({_helpers.FIND_PLOT_JS})(id);
  if (!el || !el._fullData || !el._fullLayout) return null;
  const traces = Array.from(el.querySelectorAll('g.trace'));
  return {{names: el._fullData.map(t => t.name),
          x: el._fullData.map(t => t.x ? Array.from(t.x) : null),
          y: el._fullData.map(t => t.y ? Array.from(t.y) : null),
          drawn: traces.length, points: el.querySelectorAll('path.point').length,
          lines: el.querySelectorAll('.cartesianlayer g.trace path.js-line').length,
          rings: el.querySelectorAll('.shapelayer path').length,
          meta: el.layout.meta}};
}}"""


def test_the_tab_draws_the_mode_shape_and_the_design_mark(browser: Any, dash_server: Any) -> None:
    page = _helpers.open_dashboard(browser, dash_server.url, timeout=90.0)
    try:
        _helpers.click_tab(page, "Mode & controller")
        page.wait_for_function(f"""() => {{ const d = ({DRAWN_JS})('gain_locus');
            return d && d.names.some(n => n && n.startsWith('design (1×)')) && d.points > 0; }}""",
                               timeout=60_000)
        page.wait_for_function(f"() => {{ const d = ({DRAWN_JS})('mode_shape'); "
                               "return d && d.lines >= 5; }", timeout=60_000)
        shape = page.evaluate(DRAWN_JS, "mode_shape")
        locus = page.evaluate(DRAWN_JS, "gain_locus")
        _helpers.assert_no_page_errors(page)
    finally:
        page.close()
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    ms = mode_shape(a.modes)
    assert shape["lines"] == len(ms.states)                       # one arrow drawn per state
    assert shape["rings"] >= 4                                    # the compass' grid is drawn
    tips = np.array([x[1] for x in shape["x"]]) + 1j * np.array([y[1] for y in shape["y"]])
    np.testing.assert_allclose(np.degrees(np.angle(tips)), ms.phase_deg, atol=1e-9)
    np.testing.assert_allclose(np.abs(tips), ms.magnitude, atol=1e-12)
    ll = om.design_lead_lag(a.lin, "M2", "delta", 0.15, u_min=-0.1, u_max=0.1)
    k = next(i for i, n in enumerate(locus["names"]) if n and n.startswith("design (1×)"))
    em = complex(ll.design["em_closed_loop"])
    assert locus["x"][k][0] == pytest.approx(em.real, abs=1e-9)
    assert locus["y"][k][0] == pytest.approx(em.imag, abs=1e-9)
    assert locus["meta"]["controller"] == "lead-lag M2 → δ"
