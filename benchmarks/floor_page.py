"""viser's floor: the same client showing only the default bars, for ``bench_page_load --floor``.

A page load on this shared 2-core machine with software WebGL costs more or
less from one hour to the next (the same code measured 1.84 s and 2.41 s).
This server sends a new page nothing but the two Selection bar charts of the
default setting (the same SVG, :mod:`owpp_dash.figures.svg_bars`), with the
same unpacked client (:mod:`owpp_dash.server.served_client`) and no theme, panels or
controls: the time to its bars is what viser's client itself costs at that
moment, and the dashboard's own part is the difference.

Usage (as a script: it serves until killed)::

    python benchmarks/floor_page.py PORT
"""

from __future__ import annotations

import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from types import TracebackType

__all__ = ["FloorServer", "serve"]


def serve(port: int) -> None:
    """Serve the floor page on 127.0.0.1:``port`` until killed."""
    import viser

    from owpp_dash import figures as fg
    from owpp_dash.controls.panel import Display
    from owpp_dash.pipeline import analysis as pa
    from owpp_dash.server import served_client
    from owpp_dash.views.panel import BARS_FRAME
    from owpp_dash.views.result_views import bar_figures

    a = pa.analyse(pa.DashInputs())
    assert isinstance(a, pa.Analysis)
    figs = bar_figures(a, a, Display())
    with served_client.serving(served_client.prepare()):
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)

    @server.on_client_connect
    def _(client: viser.ClientHandle) -> None:
        for key in ("ctrl_bars", "obs_bars"):
            client.gui.add_html(BARS_FRAME.format(fg.bars_svg(figs[key])))

    print(f"serving at http://127.0.0.1:{server.get_port()}", flush=True)
    while True:
        time.sleep(1.0)


class FloorServer:
    """The floor page in a subprocess (a context manager); ``url`` once it serves."""

    def __init__(self, port: int, timeout: float = 60.0) -> None:
        self.url = f"http://127.0.0.1:{port}"
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), str(port)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + timeout
        while True:
            try:
                urllib.request.urlopen(self.url, timeout=2).read(100)
                return
            except OSError:
                if time.monotonic() > deadline or self.proc.poll() is not None:
                    self.stop()
                    raise RuntimeError(f"the floor page did not serve at {self.url}") from None
                time.sleep(0.2)

    def stop(self) -> None:
        """End the subprocess."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)

    def __enter__(self) -> FloorServer:
        return self

    def __exit__(self, *exc: type[BaseException] | BaseException | TracebackType | None) -> None:
        self.stop()


if __name__ == "__main__":
    serve(int(sys.argv[1]))
