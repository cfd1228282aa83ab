"""Memory (issue 13, Deliver 6): 500 runs from one client do not grow the server's RSS.

**Load**: one in-process session (tests/harness.py: a real viser server on
127.0.0.1, a websocket client) presses *Run* ``N_RUNS`` times, waiting for
each to finish: a 2 s custom disturbance (ΔPm step, no fault), mostly the
nonlinear model and every fifth run the linear one; every tenth run the Pw
slider moves between two values (a new analysis, a new run key) and the
controller changes (lead-lag, PSS, none in turn); every 100th run, from the
50th, is a neural one (all at one operating point: one pre-training, during
the warm-up).

**Asserted**: the resident set size (``VmRSS`` of /proc/self/status, after
``gc.collect()``) after the last run is less than 5 % above the one after a
warm-up of ``N_WARM`` runs; every run finished; the session keeps at most one
run per controller kind. The figures are printed.
"""

from __future__ import annotations

import gc
import logging
from pathlib import Path
from typing import Any

import harness as _harness  # noqa: E402  (tests/ is on the path)
import pytest

from owpp_dash.pipeline import runs as pr

N_RUNS = 500
N_WARM = 50
MODELS = {"nonlinear": "nonlinear (full model)", "linear": "linear (small-signal)"}


def _rss_kib() -> int:
    """Resident set size of this process (KiB), from /proc/self/status."""
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def _run(c: Any, kind: str, model: str) -> str:
    """Choose ``kind`` and ``model``, press Run, wait for its new run; its status."""
    k = c.controls
    if k.ctrl_kind.value != kind:
        c.set(k.ctrl_kind, kind)
    if k.sim_model.value != MODELS[model]:
        c.set(k.sim_model, MODELS[model])
    prev = c.session.model.runs_copy().get(kind)

    def done() -> Any:
        rec = c.session.model.runs_copy().get(kind)
        return (rec is not None and rec is not prev and c.session.jobs.simulation.wait_idle(0.0)
                and "Finished" in k.run_status.content and rec)
    c.click(k.run_group, "Run")
    return c.wait_for(done, timeout=120, what=f"run of {kind} ({model})").status


def test_five_hundred_runs_from_one_client_keep_rss_within_five_percent(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setenv("OWPP_CACHE_DIR", str(tmp_path / "cache"))
    caplog.set_level(logging.ERROR)
    statuses: dict[str, int] = {}
    with _harness.harness() as h:
        c = h.connect()
        c.settle()
        k = c.controls
        c.set(k.dist, pr.DISTURBANCES["custom"])
        c.set(k.fault_loc, "no fault")
        c.set(k.t_end, "2")
        c.settle()
        rss = {}
        for i in range(N_RUNS):
            if i % 10 == 0:
                c.set(k.sliders["Pw"], (0.85, 0.9)[(i // 10) % 2])
                c.settle(simulation=False)
            kind = "neural" if i % 100 == 49 else ("lead-lag", "PSS", "none")[(i // 10) % 3]
            s = _run(c, kind, "linear" if i % 5 == 4 else "nonlinear")
            statuses[s] = statuses.get(s, 0) + 1
            if i + 1 in (N_WARM, N_RUNS):
                gc.collect()
                rss[i + 1] = _rss_kib()
        kept = c.session.model.runs_copy()
    growth = rss[N_RUNS] / rss[N_WARM] - 1
    print(f"\nmemory: RSS after {N_WARM} runs {rss[N_WARM] / 1024:.1f} MiB, after {N_RUNS} "
          f"{rss[N_RUNS] / 1024:.1f} MiB ({growth * 100:+.2f} %); statuses {statuses}")
    assert sum(statuses.values()) == N_RUNS and "cancelled" not in statuses
    assert set(kept) <= set(pr.CONTROLLER_KINDS)
    assert growth < 0.05
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert not errors, [r.getMessage() for r in errors[:5]]
