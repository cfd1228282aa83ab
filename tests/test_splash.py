"""The splash: the defaults' Selection bars inside the served page (owpp_dash.views.splash).

What it draws is checked against the model (the analysis of the defaults),
and where it goes in the page against the page viser serves. Its behaviour in
a browser (painted before viser's client, gone once the client's bars are
painted, no bars for a link) is in ``tests/browser/test_dashboard.py``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from owpp_dash.controls.settings_fields import FIELDS
from owpp_dash.figures.svg_bars import read_meta
from owpp_dash.pipeline import analysis as pa
from owpp_dash.server import served_client as scl
from owpp_dash.views import splash

_SVG_RE = re.compile(r"<svg\b.*?</svg>", re.S)
_Y_RE = re.compile(r'data-y="([^"]*)"')


def _charts(markup: str) -> dict[str, str]:
    return {read_meta(svg)["id"]: svg for svg in _SVG_RE.findall(markup)}


def test_the_splash_draws_the_analysis_of_the_defaults() -> None:
    markup = splash.splash_html()
    charts = _charts(markup)
    assert set(charts) == {"ctrl_bars", "obs_bars"}
    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    for plot, want in (("ctrl_bars", a.measures.controllability),
                       ("obs_bars", a.measures.observability)):
        drawn = [float(v) for v in _Y_RE.findall(charts[plot])]
        np.testing.assert_allclose(drawn, want, rtol=1e-12, atol=0)
        meta = read_meta(charts[plot])
        assert meta["stale"] is False and meta["inputs"]["Pw"] == pa.DashInputs().Pw


def test_the_caption_names_the_setting_the_bars_are_of() -> None:
    d = pa.DashInputs()
    caption = splash.default_caption(d)
    numbers = dict(re.findall(r"(\w+) = ([-\d.e]+)", caption))
    assert {k: float(v) for k, v in numbers.items()} == {"Pw": d.Pw, "Qw": d.Qw, "P": d.P,
                                                          "Vt": d.Vt}
    assert caption in splash.splash_html()


def test_the_link_check_knows_every_settings_key_and_the_caption_is_escaped() -> None:
    markup = splash.splash_markup("<svg></svg>", "<svg></svg>", "a <b> & c")
    keys = re.search(r"keys = (\[[^\]]*\])", markup)
    assert keys is not None and set(json.loads(keys.group(1))) == {f.key for f in FIELDS}
    assert "a &lt;b&gt; &amp; c" in markup and "a <b>" not in markup
    assert f'id="{splash.SPLASH_ID}"' in markup and splash.SPLASH_ID in splash.REMOVE_JS
    assert f"{int(splash.STALLED_AFTER_S * 1000)}" in markup
    # after viser's first picture: gone, unless linked; a linked one waits at most LINK_WAIT_S
    js = splash.AFTER_FIRST_PAINT_JS
    assert splash.SPLASH_ID in js and splash.LINKED_CLASS in js
    assert f"setTimeout(() => s.remove(), {int(splash.LINK_WAIT_S * 1000)})" in js


def test_infeasible_defaults_give_no_splash(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pa, "analyse", lambda inputs: pa.Infeasible(
        inputs=inputs, stage="operating point", message="no solution"))
    assert splash.splash_html() == ""


def test_the_splash_goes_first_into_the_body_of_the_served_page(tmp_path: Path) -> None:
    markup = splash.splash_html()
    root = scl.prepare(tmp_path, splash=markup)
    plain = scl.prepare(tmp_path)
    assert root is not None and plain is not None and root != plain   # one directory each
    page = (root / "index.html").read_text(encoding="utf-8")
    body = re.search(r"<body[^>]*>", page)
    assert body is not None and page[body.end():].startswith(markup)
    assert page.count(splash.SPLASH_ID) == markup.count(splash.SPLASH_ID)
    assert page.replace(markup, "") == (plain / "index.html").read_text(encoding="utf-8")
    with pytest.raises(scl.UnpackError, match="no <body>"):
        scl.with_splash("<html></html>", markup)
