"""Load (issue 13, Deliver 6): 12 sessions run Compare all at once; a 13th keeps working.

**Load**: 12 in-process sessions (tests/harness.py: a real viser server on
127.0.0.1, websocket clients, no browser) at the heavy Table 1 point each
press *Compare all* (none, PSS, lead-lag, neural: 48 nonlinear runs) at the
same moment; meanwhile a probe session moves its Pw slider again and again
(tests/load_harness.py times each move until its websocket receives the fresh
bar figure; the figures are printed, the budget lives in
benchmarks/bench_load.py).

**Asserted**: every session finishes with one run per controller kind, each
ending "ok" or "pole_slip" (uncontrolled) with finite traces; the probe got a
fresh figure for every move (its Pw, not stale) and each analysis it held is
exactly ``pipeline.analyse`` of its inputs; the load neither cancels nor mixes
results between sessions; no ERROR log record. The only time bound is a
generous one that catches a hang.
"""

from __future__ import annotations

import dataclasses
import logging
import statistics
from pathlib import Path

import load_harness as _load  # noqa: E402  (tests/ is on the path, as for harness)
import numpy as np
import pytest

from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr

N_SESSIONS = 12


def test_twelve_sessions_compare_at_once_and_a_probe_keeps_getting_fresh_results(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setenv("OWPP_CACHE_DIR", str(tmp_path / "cache"))
    caplog.set_level(logging.ERROR)
    h = _load.Harness()
    try:
        r = _load.run_load(h, N_SESSIONS, timeout=600.0)
    finally:
        h.close()
    trips = sorted(r.round_trips)
    print(f"\nload: {N_SESSIONS} sessions, Compare all in {r.wall_s:.1f} s wall, "
          f"{r.cpu_s:.1f} CPU-s; probe {len(trips)} moves, median "
          f"{statistics.median(trips) * 1e3:.0f} ms, p90 {trips[int(0.9 * (len(trips) - 1))] * 1e3:.0f} ms")
    # every session finished with a run per controller
    assert len(r.runs) == N_SESSIONS
    for runs, status in zip(r.runs, r.statuses, strict=True):
        assert "Finished" in status
        assert tuple(runs) == pr.CONTROLLER_KINDS
        for kind, rec in runs.items():
            assert rec.status in (("ok", "pole_slip") if kind == "none" else ("ok",)), (kind, rec.status)
            assert len(rec.t) > 10 and np.all(np.isfinite(rec.y["omega"])), kind
    # same inputs, same scenario: every session's runs are the same numbers
    for runs in r.runs[1:]:
        for kind in pr.CONTROLLER_KINDS:
            np.testing.assert_allclose(runs[kind].y["delta"], r.runs[0][kind].y["delta"],
                                       rtol=1e-9, atol=1e-12, err_msg=kind)
    # the probe: a fresh, correct result for each move made during the load
    assert len(r.round_trips) >= 3
    for pw, result in r.probe_inputs:
        assert isinstance(result, pa.Analysis) and result.inputs.Pw == pw
        expected = pa.analyse(dataclasses.replace(pa.DashInputs(), Pw=pw))
        assert isinstance(expected, pa.Analysis)
        np.testing.assert_allclose(result.em, expected.em, rtol=1e-9)
        np.testing.assert_allclose(result.modes.damping, expected.modes.damping, rtol=1e-9)
    errors = [rec for rec in caplog.records if rec.levelno >= logging.ERROR]
    assert not errors, [rec.getMessage() for rec in errors[:5]]
