"""The *Share this view* section: a link that reproduces the page, and a settings file.

:func:`build_share_view` adds, where it is called (any folder or tab), the
link box, *Download settings (JSON)*, *Load settings (JSON)* and a status
line, and returns a :class:`ShareView`; :meth:`ShareView.bind` wires it to a
session's controls. The settings themselves, their link and file forms and
their validation are pure (:mod:`owpp_dash.controls.settings`).

Why a page script
-----------------
A link is only useful if opening it sets the page, but the server never sees
the page's address: viser serves the page over HTTP and talks over a
websocket whose URL it builds without the page's query, and no message
carries ``window.location``. So the page has to tell the server. viser's
``gui.add_html(content)`` renders ``content`` with React's
``dangerouslySetInnerHTML``; an ``<img src="data:," onerror="...">`` in it runs
its ``onerror`` handler when the empty image fails to decode. That small
script (i) once per session finds the link box (the ``<input>`` beside the
``<label for=UUID>`` of the link box's handle), sets its value to
``location.href`` with the native ``HTMLInputElement`` value setter and
dispatches a bubbling ``input`` event, so React's ``onChange`` sends the
value to the server as if it had been typed (it reaches
:meth:`ShareView._on_link`); and (ii) each time the server re-sends the html
with a new query in ``data-query``, calls ``history.replaceState`` so the
address bar always holds the link of what the page shows (copying the address
shares the view). The call waits until the query has been still for 0.2 s:
a slider drag re-sends the html up to 60 times a second, and browsers may
refuse frequent ``replaceState`` calls (Safari: more than 100 in 30 s; the
Chromium used by the tests allows 400 in a row), which would leave the
address behind the page. viser's own URL parameters (``darkMode``, ``websocket``,
...; :data:`VISER_PARAMS`) are kept in the address and are not settings.

The link box also takes a pasted link: a person may load a colleague's link
into an open page. Errors go to the status line (and, for the page's own
address, a notification); details to the log.
"""

from __future__ import annotations

import html
import logging
import threading
import urllib.parse
from collections.abc import Callable
from dataclasses import dataclass, field

import viser

from owpp_dash import viser_compat
from owpp_dash.controls import panel as ct
from owpp_dash.controls import settings as st

__all__ = ["ShareView", "build_share_view", "VISER_PARAMS", "FILE_NAME", "split_link",
           "page_script"]

log = logging.getLogger(__name__)

FILE_NAME = "owpp-dash-settings.json"
"""Name of the downloaded settings file."""

VISER_PARAMS = frozenset({
    "websocket", "darkMode", "showStats", "fixedDpr", "logCamera", "hideViserLogo",
    "playbackPath", "dummyWindowDimensions", "dummyWindowTitle", "forceOrbitOriginTool",
    "initialCameraPosition", "initialCameraLookAt", "initialCameraUp", "initialCameraFov",
    "initialCameraNear", "initialCameraFar"})
"""URL parameters viser's client reads itself (viser 1.1.1 client/src): kept, not settings."""

_JS = """(function (img) {
  img.onerror = null;
  var uuid = img.dataset.input, seen = (window.__owppShare = window.__owppShare || {});
  if (!seen[uuid]) {
    seen[uuid] = true;
    var tries = 0;
    var report = function () {
      var node = document.querySelector('label[for="' + uuid + '"]'), box = null;
      for (var k = 0; k < 6 && node && !box; k++) {
        node = node.parentElement;
        box = node && node.querySelector('input');
      }
      if (!box) { if (++tries < 300) setTimeout(report, 100); return; }
      var set = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
      set.call(box, window.location.href);
      box.dispatchEvent(new Event('input', {bubbles: true}));
    };
    report();
  }
  var q = img.dataset.query;
  if (q !== undefined) {
    var s = [img.dataset.keep, q].filter(function (x) { return x; }).join('&');
    clearTimeout(window.__owppShareTimer);     // latest wins (see the module docstring)
    window.__owppShareTimer = setTimeout(function () {
      window.history.replaceState(window.history.state, '',
                                  window.location.pathname + (s ? '?' + s : '') + window.location.hash);
    }, REPLACE_DELAY_MS);
  }
})(this)""".replace("REPLACE_DELAY_MS", "200")


def page_script(input_uuid: str, query: str | None = None, keep: str = "") -> str:
    """The html of the page script (see the module docstring).

    Parameters
    ----------
    input_uuid : str
        The link box's handle uuid (its ``<label for=...>``).
    query : str or None
        The settings query to put into the address bar; None: leave it alone.
    keep : str
        viser's own parameters of the page's address, kept in front.
    """
    attrs = f'data-input="{html.escape(input_uuid)}" data-keep="{html.escape(keep)}"'
    if query is not None:
        attrs += f' data-query="{html.escape(query)}"'
    return (f'<img src="data:," alt="" style="display:none" {attrs} '
            f'onerror="{html.escape(_JS)}">')


def split_link(link: str) -> tuple[str, str, str]:
    """``(page address without query, settings query, viser's own parameters)`` of a link.

    A bare query (``"?pw=0.5"`` or ``"pw=0.5"``) has an empty address.
    """
    text = link.strip()
    if "://" in text:
        u = urllib.parse.urlsplit(text)
        base, query = urllib.parse.urlunsplit((u.scheme, u.netloc, u.path, "", "")), u.query
    else:
        base, query = "", text.partition("#")[0].lstrip("?")
    ours, theirs = [], []
    for part in query.split("&"):
        if part:
            name = urllib.parse.unquote_plus(part.partition("=")[0])
            (theirs if name in VISER_PARAMS else ours).append(part)
    return base, "&".join(ours), "&".join(theirs)


@dataclass
class ShareView:
    """The share section's handles (per browser) and its link state."""

    link: viser.GuiTextHandle
    script: viser.GuiHtmlHandle
    download: viser.GuiButtonHandle
    upload: viser.GuiUploadButtonHandle
    status: viser.GuiMarkdownHandle
    base: str = ""
    """The page's address without query (learnt from the page script)."""
    keep: str = ""
    query: str | None = None
    """The query last put into the address bar (None: not yet)."""
    shown: str = ""
    """The link last written into the box."""
    _lock: threading.RLock = field(default_factory=threading.RLock)
    _applying: bool = False
    _reported: bool = False
    _warned: bool = False
    _read: Callable[[], st.DashSettings] | None = None
    _apply: Callable[[st.DashSettings], None] | None = None
    _notify: Callable[..., None] | None = None
    _on_refused: Callable[[], None] | None = None

    # ------------------------------------------------------------ wiring
    def bind(self, controls: ct.Controls, request_analysis: Callable[[], None],
             notify: Callable[..., None], *,
             on_refused: Callable[[], None] | None = None) -> None:
        """Wire to a session: read/apply its controls, analyse after a load, notify on errors;
        ``on_refused()`` after the page's own address was refused (its settings not applied)."""
        def apply(s: st.DashSettings) -> None:
            st.apply_settings(controls, s)
            request_analysis()

        self._read = lambda: st.settings_from_controls(controls)
        self._apply, self._notify, self._on_refused = apply, notify, on_refused
        for h in st.settings_handles(controls):
            h.on_update(lambda _e: self.refresh())
        self.link.on_update(self._on_link)
        self.upload.on_upload(self._on_upload)
        self.download.on_click(self._on_download)
        if self.link.value:             # the page reported its address before this bind
            self.take_link(str(self.link.value))

    # ------------------------------------------------------------- state
    def current_link(self, s: st.DashSettings) -> str:
        """The link of ``s`` on this page's address."""
        q = st.to_query(s)
        return self.base + (f"?{q}" if q else "")

    def refresh(self, *, address: bool = True) -> st.DashSettings | None:
        """Show the link of the controls' settings (and put it into the address bar).

        Returns the settings, or None when a control holds a value a link
        cannot carry (the status says which; the last link stays).
        """
        with self._lock:
            if self._applying or self._read is None:
                return None
            try:
                s = self._read()
            except st.SettingsError as exc:
                self.status.content = f"⚠ No link for this page: {exc}"
                self._warned = True
                return None
            if self._warned:            # the controls are fine again
                self.status.content, self._warned = "", False
            if not self._reported:      # the page has not told its address yet
                return s
            self.shown = self.current_link(s)
            self.link.value = self.shown
            q = st.to_query(s)
            if address and q != self.query:
                self.query = q
                self.script.content = page_script(viser_compat.element_uuid(self.link), q, self.keep)
            return s

    def load(self, s: st.DashSettings, source: str) -> None:
        """Put ``s`` into the controls, analyse, show the new link; say so in the status."""
        assert self._apply is not None, "bind() first"
        with self._lock:
            self._applying = True
            try:
                self._apply(s)
            finally:
                self._applying = False
            self.refresh()
        q = st.to_query(s)
        self.status.content = (f"✅ Set from {source}: " + (", ".join(q.split("&")) if q
                                                           else "the defaults") + ".")

    def _error(self, exc: st.SettingsError, source: str, *, notify: bool) -> None:
        log.info("settings from %s not applied: %s", source, exc.problems)
        self.status.content = f"⚠ {exc}"
        if notify and self._notify is not None:
            self._notify("Settings not applied", str(exc), color="red", auto_close_seconds=15.0)

    # ----------------------------------------------------------- events
    def _on_link(self, event: viser.GuiEvent) -> None:
        if event.client is not None:      # not the server's own update of the box
            self.take_link(str(self.link.value))

    def take_link(self, text: str) -> None:
        """Set the page from a link; the first one is the page's address (from the page script)."""
        base, query, keep = split_link(text)
        with self._lock:
            first = not self._reported
            if first:
                self.base, self.keep, self._reported = base, keep, True
            elif text == self.shown:
                return
        source = "the link"
        try:
            s = st.from_query(query)
        except st.SettingsError as exc:
            self._error(exc, source, notify=first)
            self.refresh(address=False)   # the box shows the page; the address keeps the link
            if first and self._on_refused is not None:
                self._on_refused()
            return
        if first and not query:
            self.refresh()
            return
        self.load(s, source)

    def _on_upload(self, _event: viser.GuiEvent) -> None:
        f = self.upload.value
        source = f"the file “{f.name}”"
        try:
            s = st.from_json(f.content)
        except st.SettingsError as exc:
            self._error(exc, source, notify=True)
            return
        self.load(s, source)

    def _on_download(self, event: viser.GuiEvent) -> None:
        s = self.refresh()
        if s is None or event.client is None:
            self.status.content = self.status.content or "⚠ No settings to download."
            return
        event.client.send_file_download(FILE_NAME, st.to_json(s).encode("utf-8"),
                                        save_immediately=True)
        self.status.content = f"Downloaded {FILE_NAME}."


_HELP = """\
The link below opens the dashboard with everything set as now (operating
point, options, controller, disturbance); the address bar holds the same
link. Paste a link here to load it, or save and load a settings file.
"""


def build_share_view(gui: viser.GuiApi) -> ShareView:
    """Build the share section where called (e.g. inside a folder or tab); then :meth:`ShareView.bind`."""
    gui.add_markdown(_HELP)
    link = gui.add_text("Link", "", hint="Copy to share this view; paste a link to load it")
    script = gui.add_html(page_script(viser_compat.element_uuid(link)))
    download = gui.add_button("Download settings (JSON)", icon=viser.Icon.DOWNLOAD)
    upload = gui.add_upload_button("Load settings (JSON)", icon=viser.Icon.UPLOAD,
                                   mime_type="application/json,.json")
    status = gui.add_markdown("")
    return ShareView(link=link, script=script, download=download, upload=upload, status=status)
