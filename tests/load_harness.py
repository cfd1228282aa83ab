"""Load driver shared by tests/test_load.py and benchmarks/bench_load.py.

``N`` in-process sessions (tests/harness.py: a real viser server, websocket
clients, no browser) press *Compare all* (none, PSS, lead-lag, neural) at
once; meanwhile a probe session moves its Pw slider again and again and times
each move from the moment its ``GuiUpdateMessage`` is sent to the moment the
probe's websocket receives the controllability-bar figure whose metadata
carries the new Pw and is not stale (what a browser would draw).
"""

from __future__ import annotations

import dataclasses
import resource
import sys
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))
from harness import Client, Harness  # noqa: E402  (the tests' in-process harness)

from owpp_dash.figures.svg_bars import read_meta  # noqa: E402

__all__ = ["ProbeClient", "LoadResult", "run_load", "cpu_seconds"]

PROBE_VALUES = tuple(round(0.70 + 0.01 * k, 2) for k in range(30))
"""Pw values the probe cycles through (all feasible at the default setting)."""


def cpu_seconds() -> float:
    """User + system CPU time of this process so far (s)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


class ProbeClient(Client):
    """A harness client that time-stamps each controllability figure it receives.

    Attributes
    ----------
    arrivals : list of (float, float, bool)
        ``(time.perf_counter(), Pw in the figure's meta, stale)`` per figure received.
    """

    def __init__(self, url: str, session_of: Any) -> None:
        self.fig_uuid: str | None = None
        self.arrivals: list[tuple[float, float, bool]] = []
        self._arrived = threading.Condition()
        super().__init__(url, session_of)
        self.fig_uuid = self.views.fig_ctrl.html._impl.uuid

    def _on_messages(self, messages: list[dict[str, Any]]) -> None:
        now = time.perf_counter()
        for m in messages:
            if m.get("type") != "GuiUpdateMessage" or m.get("uuid") != self.fig_uuid:
                continue
            for v in m.get("updates", {}).values():
                meta = read_meta(v) if isinstance(v, str) else None
                if meta is not None:
                    pw = meta.get("inputs", {}).get("Pw")
                    with self._arrived:
                        self.arrivals.append((now, pw, bool(meta.get("stale"))))
                        self._arrived.notify_all()
        super()._on_messages(messages)

    def round_trip(self, pw: float, timeout: float = 60.0) -> float:
        """Move the Pw slider to ``pw``; seconds until its fresh figure is received."""
        with self._arrived:
            n = len(self.arrivals)
        t0 = time.perf_counter()
        self.send(self.controls.sliders["Pw"], pw)
        deadline = t0 + timeout
        with self._arrived:
            while True:
                hit = next((t for t, p, stale in self.arrivals[n:] if p == pw and not stale), None)
                if hit is not None:
                    return hit - t0
                left = deadline - time.perf_counter()
                if left <= 0:
                    raise TimeoutError(f"no fresh figure for Pw = {pw} within {timeout} s")
                self._arrived.wait(left)


def connect_probe(h: Harness) -> ProbeClient:
    """A :class:`ProbeClient` on ``h``'s server."""
    c = h.connect(ProbeClient)
    assert isinstance(c, ProbeClient)
    return c


@dataclasses.dataclass
class LoadResult:
    """What one load run measured."""

    round_trips: list[float]
    """Probe slider -> fresh figure received (s), in order."""
    probe_inputs: list[tuple[float, Any]]
    """(Pw sent, the analysis the probe's session held afterwards)."""
    runs: list[dict[str, Any]]
    """Each loaded session's runs by controller kind, after all finished."""
    statuses: list[str]
    """Each loaded session's run status text."""
    wall_s: float
    """From the first Compare press until every session finished."""
    cpu_s: float
    """CPU time of this process over the same span."""


def run_load(h: Harness, n_sessions: int = 12, *, timeout: float = 600.0) -> LoadResult:
    """Connect ``n_sessions`` + a probe, Compare all at once, probe until all finished.

    ``timeout`` (s) only catches a hang.
    """
    clients = [h.connect() for _ in range(n_sessions)]
    for c in clients:
        c.click(c.controls.preset, "heavy")    # the Table 1 point whose neural weights are shipped
        c.settle(timeout=timeout)
    probe = connect_probe(h)
    probe.settle(timeout=timeout)
    probe.round_trip(PROBE_VALUES[-1])          # warm the probe's path once
    cpu0, t0 = cpu_seconds(), time.perf_counter()
    for c in clients:
        c.click(c.controls.run_group, "Compare all")

    def finished(c: Client) -> bool:
        return "Finished" in c.controls.run_status.content and c.session.jobs.simulation.wait_idle(0.0)

    trips: list[float] = []
    inputs: list[tuple[float, Any]] = []
    while not all(finished(c) for c in clients):
        pw = PROBE_VALUES[len(trips) % len(PROBE_VALUES)]
        trips.append(probe.round_trip(pw))
        inputs.append((pw, probe.session.model.snapshot().result))
        if time.perf_counter() - t0 > timeout:
            raise TimeoutError(f"the {n_sessions} Compare runs did not finish within {timeout} s")
    wall, cpu = time.perf_counter() - t0, cpu_seconds() - cpu0
    return LoadResult(trips, inputs, [c.session.model.runs_copy() for c in clients],
                      [c.controls.run_status.content for c in clients], wall, cpu)
