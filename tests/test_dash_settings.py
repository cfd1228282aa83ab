"""Settings you can save and share: the link and file codecs, their validation, the session.

The codecs are pure (``owpp_dash.controls.settings``): random valid settings go through
the query and the JSON file and come back equal; every kind of bad input gives
a sentence naming the key, the value and the limit. The share view is driven
in-process (``tests/harness.py``): the link box gets what the page script sends
(the page's address), and the session must end with its controls *and* its
analysis at the link's values; the downloaded file loads back; an upload
through viser's file-transfer messages sets the page.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import re
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hst

import owpp_model as om
from owpp_dash.content import names
from owpp_dash.controls import panel as ctl
from owpp_dash.controls import settings as st
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_dash.views import share_view as sv

_spec = importlib.util.spec_from_file_location("owpp_dash_harness_settings",
                                               Path(__file__).with_name("harness.py"))
assert _spec is not None and _spec.loader is not None
_harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_harness)

F = {f.key: f for f in st.FIELDS}
NO_HVDC = om.ModelOptions(hvdc=False)


# ------------------------------------------------------------ strategies
def _value(f: st.Field, *, wide: bool) -> hst.SearchStrategy[Any]:
    if f.kind == "bool":
        return hst.booleans()
    if f.kind == "choice":
        return hst.sampled_from(tuple(f.choices))
    hi = f.hi if math.isfinite(f.hi) else (1e300 if wide else 50.0)
    lo = f.lo if math.isfinite(f.lo) else (-1e300 if wide else -0.5)
    return hst.floats(lo, hi, exclude_min=f.lo_open, allow_nan=False, allow_infinity=False)


@hst.composite
def valid_settings(draw: Any, wide: bool = True) -> st.DashSettings:
    """Any settings the page can hold (the pair is one the model then has: without HVDC, or
    with or without vector control, whose inputs differ)."""
    values = {f.attr: draw(_value(f, wide=wide)) for f in st.FIELDS}
    if not values["hvdc"]:
        values["ctrl_input"] = draw(hst.sampled_from(
            [i for i in om.CONTROL_INPUTS if i in NO_HVDC.inputs()]))
        values["ctrl_output"] = draw(hst.sampled_from(NO_HVDC.outputs()))
    else:
        o = om.ModelOptions(converter_control="vector" if values["frame"] == "vector" else "open_loop")
        if values["ctrl_input"] not in o.inputs():
            values["ctrl_input"] = draw(hst.sampled_from(
                [i for i in om.CANDIDATE_INPUTS if i in o.inputs()]))
        if values["ctrl_output"] not in o.outputs():
            values["ctrl_output"] = draw(hst.sampled_from(o.outputs()))
    return st.DashSettings(**values)


# ------------------------------------------------------------ round trips
@settings(max_examples=300, deadline=None)
@given(valid_settings())
def test_any_valid_settings_come_back_equal_from_the_link_and_the_file(s: st.DashSettings) -> None:
    q = st.to_query(s)
    assert st.from_query(q) == s
    assert st.from_query("?" + q) == s
    assert st.from_json(st.to_json(s)) == s
    assert st.from_json(st.to_json(s).encode()) == s
    # the link holds exactly the values that differ from the page's defaults, each once
    d = st.DashSettings()
    keys = [part.split("=", 1)[0] for part in q.split("&") if part]
    assert keys == [f.key for f in st.FIELDS if getattr(s, f.attr) != getattr(d, f.attr)]
    assert " " not in q and "+" not in q          # nothing a mail client or a URL bar mangles


def test_the_defaults_make_an_empty_link_and_a_file_of_every_value() -> None:
    d = st.DashSettings()
    assert st.to_query(d) == ""
    doc = json.loads(st.to_json(d))
    assert doc["format"] == "owpp-dash-settings" and doc["version"] == 1
    assert list(doc["settings"]) == [f.key for f in st.FIELDS]
    assert st.from_query("") == d and st.from_json('{"format": "owpp-dash-settings", '
                                                   '"version": 1, "settings": {}}') == d


def test_floats_are_written_exactly_and_short() -> None:
    for x in (0.1 + 0.2, 1e-5, 99.5, 1e-20, 5e-324, 0.47000000000000003):
        s = dataclasses.replace(st.DashSettings(), D=x)
        text = st.to_query(s).split("=", 1)[1]
        assert float(text) == x and len(text) <= len(repr(x))


def test_without_hvdc_a_link_gets_the_input_the_page_then_offers() -> None:
    s = st.from_query("hvdc=0")
    offered = [i for i in om.CONTROL_INPUTS if i in NO_HVDC.inputs()]
    assert s.ctrl_input == offered[0] and s.ctrl_output == "delta"
    assert st.from_query(st.to_query(s)) == s


# ------------------------------------------------------------ validation
def _problems(query: str) -> list[str]:
    with pytest.raises(st.SettingsError) as info:
        st.from_query(query)
    assert isinstance(info.value, ValueError)
    for p in info.value.problems:
        assert p.endswith(".") and p in str(info.value)
    return info.value.problems


def _limit(f: st.Field) -> str:
    return f"{f.lo:g} to {f.hi:g}"


@pytest.mark.parametrize("key", ["pw", "qw", "p", "vt", "zeta"])
def test_a_value_out_of_a_slider_range_names_the_key_value_and_range(key: str) -> None:
    f = F[key]
    for bad in (f.hi + 0.5, f.lo - 0.5):
        (p,) = _problems(f"{key}={bad!r}")
        assert p.startswith(f"{key}={bad!r} (“{f.label}”)") and "out of range" in p
        assert _limit(f) in p


@pytest.mark.parametrize(("query", "limit"), [
    ("ka=-1", "0 to 1000"), ("d=-0.5", "0 to 100"), ("x3=0", "greater than 0"),
    ("cycles=0", "greater than 0"), ("tend=-3", "greater than 0"), ("tf=-1", "0 to 300")])
def test_a_value_below_the_model_limit_names_the_limit(query: str, limit: str) -> None:
    (p,) = _problems(query)
    assert p.startswith(query) and limit in p


@pytest.mark.parametrize("bad", ["nan", "NaN", "inf", "-inf", "1e999", "-Infinity"])
def test_a_non_finite_number_is_refused(bad: str) -> None:
    (p,) = _problems(f"pw={bad}")
    assert p.startswith(f"pw={bad}") and "not a finite number" in p and _limit(F["pw"]) in p


@pytest.mark.parametrize("bad", ["abc", "1_0", "0x1", "1,5", "0.5.1", "--1", " 0.5"])
def test_a_malformed_number_is_refused(bad: str) -> None:
    (p,) = _problems(f"pw={bad.replace(' ', '%20')}")
    assert p.startswith(f"pw={bad}") and "not a number" in p


@pytest.mark.parametrize("key", [f.key for f in st.FIELDS if f.kind == "choice"])
def test_a_choice_not_offered_lists_the_options(key: str) -> None:
    (p,) = _problems(f"{key}=nope")
    assert p.startswith(f"{key}=nope (“{F[key].label}”)") and "not an option" in p
    for value in F[key].choices:
        assert value in p


def test_signal_options_are_listed_with_their_display_names() -> None:
    (p,) = _problems("in=delta9")
    for i in om.CONTROL_INPUTS:
        assert (i if names.display(i) == i else f"{i} ({names.display(i)})") in p
    (p,) = _problems("out=Vx")
    assert "Phvdc (P HVDC)" in p and "omega (Δω)" in p


def test_a_pair_the_model_has_not_without_hvdc_is_refused() -> None:
    p_in, p_out = _problems("hvdc=0&in=M2&out=Vdc")
    assert p_in.startswith("in=M2") and "needs the HVDC link" in p_in and "Upss" in p_in
    assert p_out.startswith("out=Vdc") and names.describe("Vdc") in p_out
    for o in NO_HVDC.outputs():
        assert o in p_out


def test_unknown_repeated_empty_and_bool_problems_are_sentences_naming_the_key() -> None:
    (p,) = _problems("colour=red")
    assert "“colour” is not a setting" in p and all(f.key in p for f in st.FIELDS)
    assert "given twice" in _problems("pw=0.5&pw=0.6")[0]
    (p,) = _problems("pw=")
    assert p.startswith("pw has no value") and _limit(F["pw"]) in p
    (p,) = _problems("hvdc=yes")
    assert p.startswith("hvdc=yes") and "1 (on) or 0 (off)" in p


def test_every_problem_of_a_link_is_reported_at_once_and_nothing_is_made() -> None:
    with pytest.raises(st.SettingsError) as info:
        st.from_query("pw=9&zz=1&frame=x&tend=nan&ka=abc")
    msg = str(info.value)
    assert msg.startswith("The link's settings were not applied (5 problems):")
    for key in ("pw=9", "“zz”", "frame=x", "tend=nan", "ka=abc"):
        assert key in msg


@pytest.mark.parametrize(("text", "says"), [
    ("{not json", "not JSON"),
    ('{"format": "other", "version": 1, "settings": {}}', "needs \"format\""),
    ('{"format": "owpp-dash-settings", "version": 2, "settings": {}}', "reads version 1"),
    ('{"format": "owpp-dash-settings", "version": 1, "settings": [1]}', "no \"settings\""),
    ('{"format": "owpp-dash-settings", "version": 1, "settings": {"pw": "0.5"}}',
     'pw="0.5" (“Pw wind P (pu)”) is not a number'),
    ('{"format": "owpp-dash-settings", "version": 1, "settings": {"pw": NaN}}',
     "pw=NaN (“Pw wind P (pu)”) is not a finite number"),
    ('{"format": "owpp-dash-settings", "version": 1, "settings": {"hvdc": "yes"}}',
     'hvdc="yes" (“HVDC link + wind farm”) is neither on nor off'),
    ('{"format": "owpp-dash-settings", "version": 1, "settings": {"size": 3}}',
     "“size” is not a setting"),
    (b"\xff\xfe\x00", "not JSON")])
def test_a_bad_settings_file_says_what_is_wrong(text: str | bytes, says: str) -> None:
    with pytest.raises(st.SettingsError) as info:
        st.from_json(text)
    assert str(info.value).startswith("The settings file was not applied") and says in str(info.value)


def test_settings_cannot_be_made_with_a_bad_value() -> None:
    with pytest.raises(st.SettingsError, match=r"pw=5 .* out of range"):
        st.DashSettings(Pw=5.0)
    with pytest.raises(st.SettingsError, match=r"ctrl=PID .* not an option"):
        st.DashSettings(ctrl_kind="PID")


# ------------------------------------------------------------ in a session
@pytest.fixture(scope="module")
def server() -> Iterator[Any]:
    h = _harness.Harness()
    yield h
    h.close()


@pytest.fixture(scope="module")
def client(server: Any) -> Iterator[Any]:
    c = server.connect()
    c.settle()
    yield c
    c.close()


def _inputs(s: st.DashSettings) -> pa.DashInputs:
    return pa.DashInputs(Pw=s.Pw, Qw=s.Qw, P=s.P, Vt=s.Vt, hvdc=s.hvdc, converter_frame=s.frame,
                         inverter_target=s.target, wind_model=s.wind, KA=s.KA, D=s.D, X3=s.X3,
                         dc_link=s.dc_link, exciter_ceiling=s.ceiling,
                         current_limit=s.current_limit)


def _applied(c: Any, s: st.DashSettings) -> None:
    """Wait until the controls hold ``s``."""
    c.wait_for(lambda: st.settings_from_controls(c.controls) == s, what="the settings applied")


def _open_link(c: Any, base: str, s: st.DashSettings) -> Any:
    """Send the link of ``s`` as the page script does; wait until the page and analysis show it."""
    share = c.session.share
    c.send(share.link, f"{base}?{st.to_query(s)}")
    _applied(c, s)
    r = c.settle()
    assert st.settings_from_controls(c.controls) == s
    assert r.inputs == _inputs(s) == ctl.read_inputs(c.controls)
    d = ctl.read_display(c.controls)
    assert (d.kind, d.sweep_var, d.controller.kind) == (s.measure, s.sweep_var, s.ctrl_kind)
    assert (d.pair_input, d.pair_output) == (s.ctrl_input, s.ctrl_output)
    return r


def test_the_page_defaults_are_the_settings_defaults(server: Any) -> None:
    c = server.connect()
    try:
        c.settle()
        k = c.controls
        assert st.settings_from_controls(k) == st.DashSettings()
        for f, h in zip(st.FIELDS, st.settings_handles(k), strict=True):
            assert h.label == f.label, f.key
            if f.slider:
                assert (h.min, h.max) == (f.lo, f.hi)
            elif f.kind == "choice" and f.key == "in":   # the inputs this model has, of all
                assert set(h.options) < set(f.choices.values())   # (id/iq sup: vector control)
            elif f.kind == "choice":
                assert tuple(h.options) == tuple(f.choices.values()), f.key
    finally:
        c.close()


def test_a_session_opened_with_a_link_ends_at_its_values(server: Any) -> None:
    c = server.connect()
    try:
        c.settle()
        share = c.session.share
        base = f"http://127.0.0.1:{server.app.port}/"
        s = st.DashSettings(Pw=0.7, Qw=0.2, P=0.5, frame="network", target="unity_pf",
                            measure="geometric", sweep_var="Qw", ctrl_kind="PSS", pss_signal="Pe", zeta=0.2,
                            dist="custom", dPm=-0.02, fault_loc="pcc", fault_t=2.5, t_end=12.0)
        # the page script sends the whole address, viser's own parameters included
        c.send(share.link, f"{base}?darkMode=&{st.to_query(s)}")
        _applied(c, s)
        r = c.settle()
        assert isinstance(r, pa.Analysis) and r.inputs == _inputs(s)
        a = pa.analyse(_inputs(s))
        assert isinstance(a, pa.Analysis) and r.em == pytest.approx(a.em, rel=1e-12)
        assert all(h.visible for h in c.controls.custom_disturbance)
        assert ctl.read_disturbance(c.controls) == pr.DisturbanceSpec(
            preset="custom", dPm=-0.02, fault_location="pcc", fault_t=2.5, t_end=12.0)
        q = st.to_query(s)
        assert share.link.value == f"{base}?{q}"
        assert f'data-query="{q.replace("&", "&amp;")}"' in share.script.content
        assert 'data-keep="darkMode="' in share.script.content
        assert share.status.content == "✅ Set from the link: " + ", ".join(q.split("&")) + "."
        assert c.notifications == []
        # a change on the page puts the new link into the box and the address
        c.set(c.controls.sliders["Vt"], 1.02)
        c.wait_for(lambda: "vt=1.02" in share.link.value, what="the link to follow")
        assert st.from_query(sv.split_link(share.link.value)[1]) == dataclasses.replace(s, Vt=1.02)
        c.wait_for(lambda: "vt=1.02" in share.script.content, what="the address to follow")
        c.settle()
    finally:
        c.close()


def test_the_link_follows_hvdc_off_and_says_when_a_value_cannot_be_shared(client: Any) -> None:
    share, k = client.session.share, client.controls
    _open_link(client, "http://h/", st.DashSettings())
    client.set(k.hvdc, False)
    client.settle()
    offered = [i for i in om.CONTROL_INPUTS if i in NO_HVDC.inputs()]
    assert k.ctrl_input.value == names.display(offered[0])           # the page moved it
    client.wait_for(lambda: share.link.value == f"http://h/?hvdc=0&in={offered[0]}",
                    what="the link of the page without HVDC")
    assert "No link" not in share.status.content
    # (A control holding a value a link cannot carry no longer occurs: the number boxes
    # refuse what is outside the link's ranges, tests/test_number_input.py.)
    client.click(k.preset, "heavy")             # changes made by the server are followed too
    client.wait_for(lambda: share.link.value.startswith(
        f"http://h/?pw={om.HEAVY.Pw:g}&qw={om.HEAVY.Qw:g}&p={om.HEAVY.P:g}&hvdc=0"),
        what="the link of the preset")
    client.settle()
    assert st.from_query(sv.split_link(share.link.value)[1]) == st.settings_from_controls(k)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(s=valid_settings(wide=False))
def test_random_links_pasted_into_an_open_page_set_controls_and_analysis(client: Any,
                                                                         s: st.DashSettings) -> None:
    _open_link(client, "http://127.0.0.1:1/", s)


def test_an_address_reported_before_the_view_was_bound_is_still_applied(server: Any) -> None:
    c = server.connect()
    try:
        c.settle()
        gui = c.session.client.gui
        with gui.add_folder("second share view"):
            view = sv.build_share_view(gui)
        view.link.value = "http://h/?pw=0.6&measure=residue"  # as if the page had been quicker
        view.bind(c.controls, c.session.request_analysis, c.session.notify)
        s = st.DashSettings(Pw=0.6, measure="residue")
        _applied(c, s)
        assert c.settle().inputs == _inputs(s) and view.base == "http://h/"
        assert view.link.value == "http://h/?pw=0.6&measure=residue"
    finally:
        c.close()


def test_a_bad_link_is_not_applied_and_its_sentence_is_shown(server: Any) -> None:
    c = server.connect()
    try:
        c.settle()
        share = c.session.share
        c.send(share.link, f"http://127.0.0.1:{server.app.port}/?pw=3&ctrl=PID")
        c.wait_for(lambda: c.notifications, what="the notification")
        ((title, body),) = c.notifications
        assert title == "Settings not applied"
        assert "pw=3" in body and "0 to 1.6" in body and "ctrl=PID" in body and "lead-lag" in body
        assert body in share.status.content
        assert st.settings_from_controls(c.controls) == st.DashSettings()
        assert "data-query" not in share.script.content        # the address is left as typed
        assert share.link.value == f"http://127.0.0.1:{server.app.port}/"
    finally:
        c.close()


def _upload(c: Any, handle: Any, name: str, content: bytes) -> None:
    """Send a file the way viser's upload button does (start, then one part)."""
    tid = str(uuid.uuid4())
    for msg in ({"type": "FileTransferStartUpload", "source_component_uuid": handle._impl.uuid,
                 "transfer_uuid": tid, "filename": name, "mime_type": "application/json",
                 "part_count": 1, "size_bytes": len(content)},
                {"type": "FileTransferPart", "source_component_uuid": handle._impl.uuid,
                 "transfer_uuid": tid, "part_index": 0, "content": content}):
        c._ws.send(msgspec.msgpack.encode(msg))


def test_the_downloaded_file_loads_back_into_another_page(server: Any) -> None:
    a, b = server.connect(), server.connect()
    try:
        a.settle()
        b.settle()
        s = st.DashSettings(Pw=0.3, hvdc=True, wind="constant_impedance", KA=50.0,
                            dc_link="base admittance", ctrl_kind="neural", ctrl_input="delta2",
                            ctrl_output="Vt", sim_model="linear", dist="fault")
        _open_link(a, "http://h/", s)
        a.click(a.session.share.download)
        data = a.wait_for(lambda: a.downloads.get(sv.FILE_NAME), what="the settings file")
        assert st.from_json(data) == s == st.settings_from_controls(a.controls)
        _upload(b, b.session.share.upload, "mine.json", data)
        _applied(b, s)
        assert b.settle().inputs == _inputs(s)
        assert b.session.share.status.content.startswith("✅ Set from the file “mine.json”")
        _upload(b, b.session.share.upload, "bad.json", b'{"format": "owpp-dash-settings"}')
        b.wait_for(lambda: b.notifications, what="the refusal")
        assert "version=None" in b.notifications[-1][1]
        assert st.settings_from_controls(b.controls) == s
    finally:
        a.close()
        b.close()


def test_the_page_script_is_one_img_whose_handler_names_the_link_box() -> None:
    html = sv.page_script("u-1", "pw=0.5&ctrl=PSS", "darkMode=")
    assert re.fullmatch(r'<img src="data:," [^<>]*onerror="[^"<>]*">', html)
    assert 'data-input="u-1"' in html and 'data-query="pw=0.5&amp;ctrl=PSS"' in html
    assert "data-query" not in sv.page_script("u-1")
    assert sv.split_link("http://h:1/x?darkMode=&pw=0.5#top") == ("http://h:1/x", "pw=0.5",
                                                                   "darkMode=")
    assert sv.split_link("?pw=0.5") == ("", "pw=0.5", "")


def test_the_readme_links_are_valid_and_each_sets_what_it_says() -> None:
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = text.split("### Share a view", 1)[1].split("\n## ", 1)[0]
    block = section.split("```", 2)[1]
    links = [line.split()[0] for line in block.splitlines() if line.startswith("?")]
    assert len(links) == 5                              # "five links for a class"
    got = [st.from_query(q) for q in links]
    assert got[0].ctrl_kind == "none"
    assert (got[1].Pw, got[1].Qw, got[1].P) == (om.HEAVY.Pw, om.HEAVY.Qw, om.HEAVY.P)
    assert (got[1].ctrl_kind, got[1].ctrl_input, got[1].ctrl_output) == ("lead-lag", "M2", "delta")
    assert got[2].hvdc is False and got[2].ctrl_kind == "PSS"
    assert (got[3].measure, got[3].sweep_var) == ("geometric", "Qw")
    assert (got[4].dist, got[4].dPm, got[4].fault_loc, got[4].fault_t, got[4].fault_cycles) == (
        "custom", 0.0, "pcc", 2.0, 5.0)
    spec = dataclasses.replace(pr.DisturbanceSpec(), preset="custom", dPm=got[4].dPm,
                               fault_location="pcc", fault_t=2.0, fault_cycles=5.0,
                               t_end=got[4].t_end)
    (fault,) = pr.make_scenario(spec).events                 # "only a fault"
    assert isinstance(fault, om.scenarios.Fault) and fault.location == "pcc"
    for s in got:                                        # each point has an operating point
        assert isinstance(pa.analyse(pa.DashInputs(Pw=s.Pw, Qw=s.Qw, P=s.P, hvdc=s.hvdc)),
                          pa.Analysis)
    spans = re.findall(r"`([a-z0-9\s]+)`", section.split("The keys are", 1)[1])
    listed = [k for span in spans if all(w in F for w in span.split()) for k in span.split()]
    assert sorted(listed) == sorted(F)                   # every key listed, once


def test_a_link_of_every_value_is_about_as_long_as_the_readme_says() -> None:
    s = st.DashSettings(Pw=1.23, Qw=-0.37, P=0.62, Vt=1.035, hvdc=True, frame="network",
                        target="unity_pf", wind="constant_impedance", KA=120.0, D=2.5, X3=0.55,
                        ceiling=True, current_limit=True, dc_link="base admittance",
                        measure="residue", sweep_var="Qw",
                        ctrl_kind="neural", pss_signal="Pe", ll_design="optimised",
                        ctrl_input="delta2", ctrl_output="Vt", zeta=0.25, dist="custom",
                        sim_model="linear", dPm=0.03, fault_loc="pcc", fault_t=2.0,
                        fault_cycles=5.0, t_end=15.0)
    d = st.DashSettings()
    assert [f.key for f in st.FIELDS if getattr(s, f.attr) == getattr(d, f.attr)] == ["hvdc"]
    assert abs(len(st.to_query(s)) - 280) <= 30          # README: "about 280 characters"


def test_a_hand_written_file_may_use_integers_and_leave_values_out() -> None:
    s = st.from_json('{"format": "owpp-dash-settings", "version": 1, '
                     '"settings": {"pw": 1, "ka": 100, "hvdc": 0}}')
    assert (s.Pw, s.KA, s.hvdc) == (1.0, 100.0, False)
    assert type(s.Pw) is float and type(s.KA) is float
    assert s == st.from_query("pw=1&ka=100&hvdc=0")
