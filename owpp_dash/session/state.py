"""The state of one dashboard session as plain data (no viser, no handles).

:class:`SessionModel` holds what one browser has asked for and what has been
computed for it: the latest requested analysis (inputs and display), the last
result and the last *valid* analysis, the warm start, the last sweep and the
simulation runs.

Concurrency: one lock
---------------------
The model is written by the viser callbacks (a 32-thread pool), by the
analysis worker and by the simulation worker. Every field is read and written
under :attr:`SessionModel.lock` only, and only for as long as it takes to swap
a value (never while computing or while updating GUI handles). Readers take a
consistent snapshot (:meth:`snapshot`, :meth:`runs_copy`). Results are
immutable dataclasses, so a snapshot stays valid after the lock is released.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

from owpp_dash.controls.panel import Display
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr

__all__ = ["AnalysisRequest", "PairRequest", "SimRequest", "SessionModel", "Snapshot"]


@dataclass(frozen=True)
class AnalysisRequest:
    """One analysis to compute: the inputs and how to show them.

    Attributes
    ----------
    seq : int
        Increases with every request of a session (latest wins).
    inputs : owpp_dash.pipeline.analysis.DashInputs
    display : owpp_dash.controls.panel.Display
    """

    seq: int
    inputs: pa.DashInputs
    display: Display


@dataclass(frozen=True)
class SimRequest:
    """One Run (or Compare) press, as plain values read when it was pressed.

    Attributes
    ----------
    inputs : DashInputs
        The analysis inputs at the press; the run needs their analysis.
    kinds : tuple of str
        Controller kinds to run in order.
    controllers : dict of str to ControllerSpec
        The spec of each kind.
    disturbance : DisturbanceSpec
    show_kind : str
        The kind the 3D diagram plays back when it has a run.
    """

    inputs: pa.DashInputs
    kinds: tuple[str, ...]
    controllers: dict[str, pr.ControllerSpec]
    disturbance: pr.DisturbanceSpec
    show_kind: str


@dataclass(frozen=True)
class PairRequest:
    """One Best pair press, as plain values read when it was pressed.

    Attributes
    ----------
    inputs : DashInputs
        The analysis inputs at the press (the pick is for their operating point).
    disturbance : DisturbanceSpec
        The disturbance the candidates are simulated on.
    zeta : float
        The design target damping ratio.
    """

    inputs: pa.DashInputs
    disturbance: pr.DisturbanceSpec
    zeta: float


@dataclass(frozen=True)
class Snapshot:
    """A consistent copy of the analysis side of the model."""

    request: AnalysisRequest | None
    result: pa.Analysis | pa.Infeasible | None
    valid: pa.Analysis | None
    sweep: dict[str, Any] | None


@dataclass
class SessionModel:
    """Plain state of one session; every access under :attr:`lock`.

    Attributes
    ----------
    lock : threading.RLock
    request : AnalysisRequest or None
        The latest analysis asked for.
    result : Analysis or Infeasible or None
        The result of the latest *finished* analysis.
    valid : Analysis or None
        The last valid analysis (what the views show, STALE if ``result``
        is infeasible).
    sweep : dict or None
        The last sweep (``owpp_dash.pipeline.analysis.sweep`` plus ``var``).
    sweep_key : tuple or None
        What the last sweep was computed for (inputs and display's sweep key).
    warm : WarmStart
        The last valid operating point (solver start).
    runs : dict of str to RunRecord
        The runs of the current (inputs, disturbance), by controller kind.
    runs_key : tuple or None
        What ``runs`` were computed for.
    best_pair : owpp_model.BestPair or None
        The last Best pair ranking.
    analysis_count, sim_count, stream_updates : int
        Counters (for tests and the log).
    """

    lock: threading.RLock = field(default_factory=threading.RLock, repr=False)
    request: AnalysisRequest | None = None
    result: pa.Analysis | pa.Infeasible | None = None
    valid: pa.Analysis | None = None
    sweep: dict[str, Any] | None = None
    sweep_key: tuple[Any, ...] | None = None
    warm: pa.WarmStart = field(default_factory=pa.WarmStart)
    runs: dict[str, pr.RunRecord] = field(default_factory=dict)
    runs_key: tuple[Any, ...] | None = None
    best_pair: Any = None
    analysis_count: int = 0
    sim_count: int = 0
    stream_updates: int = 0
    _seq: int = 0

    def new_request(self, inputs: pa.DashInputs, display: Display) -> AnalysisRequest:
        """Record and return the latest analysis request (numbered)."""
        with self.lock:
            self._seq += 1
            self.request = AnalysisRequest(self._seq, inputs, display)
            return self.request

    def record_result(self, result: pa.Analysis | pa.Infeasible) -> pa.Analysis | None:
        """Store a finished analysis; returns the last valid one."""
        with self.lock:
            self.result = result
            if isinstance(result, pa.Analysis):
                self.valid = result
            self.analysis_count += 1
            return self.valid

    def record_sweep(self, sweep: dict[str, Any], key: tuple[Any, ...] | None = None) -> None:
        """Store the sweep of the last valid analysis (and what it was computed for)."""
        with self.lock:
            self.sweep = sweep
            self.sweep_key = key

    def has_sweep(self, key: tuple[Any, ...]) -> bool:
        """True when the stored sweep was computed for ``key``."""
        with self.lock:
            return self.sweep is not None and self.sweep_key == key

    def record_best_pair(self, bp: Any) -> None:
        """Store the last Best pair ranking."""
        with self.lock:
            self.best_pair = bp

    def snapshot(self) -> Snapshot:
        """A consistent copy of request, result, valid and sweep."""
        with self.lock:
            return Snapshot(self.request, self.result, self.valid, self.sweep)

    def is_latest(self, request: AnalysisRequest) -> bool:
        """True while no newer analysis was requested."""
        with self.lock:
            return self.request is not None and self.request.seq == request.seq

    def start_runs(self, key: tuple[Any, ...]) -> None:
        """Keep the runs if they belong to ``key``, else start an empty set."""
        with self.lock:
            if key != self.runs_key:
                self.runs = {}
                self.runs_key = key
            self.sim_count += 1

    def put_run(self, kind: str, rec: pr.RunRecord, *, streaming: bool = False) -> None:
        """Store (or replace) the run of one controller kind."""
        with self.lock:
            self.runs[kind] = rec
            if streaming:
                self.stream_updates += 1

    def runs_copy(self) -> dict[str, pr.RunRecord]:
        """A shallow copy of the runs (the records are immutable)."""
        with self.lock:
            return dict(self.runs)
