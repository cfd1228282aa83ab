"""The *Atlas* tab's transient maps: the critical clearing time (CCT) of each controller.

On *Compute the CCT map* the session's ``transient`` worker runs
:func:`owpp_model.atlas.transient_atlas` on a :data:`CCT_GRID_N` ×
:data:`CCT_GRID_N` grid over the same axes and ranges as the ζ_min map, with
the fixed controllers of that map (designed at its ◆), the study's default
fault (7 cycles at the infinite bus at 1 s, 10 s runs) and a CCT bisected
to :data:`CCT_TOL` s up to :data:`CCT_UPPER` s. The CCT is the transient one
(the longest fault whose run passes the first swing and the back swing after
clearing, :mod:`owpp_model.atlas.swing`); each square's hover also says when
its post-fault equilibrium is small-signal unstable with that controller
(post-fault ζ_min < 0: the oscillation any fault leaves grows). Progress (simulations done of
the total expected) is shown as it goes; *Stop* (or a newer request) cancels
it within one part of at most 256 simulations. The map then stays until the
next request; it is marked STALE when the model or the conditions that are not
its axes change.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from owpp_dash.content import names
from owpp_dash.figures.atlas import atlas_figure
from owpp_dash.pipeline.analysis import DashInputs
from owpp_model.atlas import AtlasDesign
from owpp_model.atlas.transient import CCT_TOL_S, FaultSpec
from owpp_model.atlas.transient_map import (
    TRANSIENT_MAP_CONTROLLERS,
    TransientMap,
    expected_runs,
    transient_atlas,
)
from owpp_model.paper.claim3_atlas import ZETA_TOL
from owpp_model.simulation.result import Cancelled

log = logging.getLogger(__name__)

__all__ = ["CCT_GRID_N", "CCT_MAPS", "CCT_TOL", "CCT_UPPER", "GROWS", "CctJob", "compute_cct", "cct_figure",
           "cct_summary", "cct_values", "has_map", "is_stale"]

CCT_GRID_N = 12
"""Cells per axis of the CCT map (144 cells: 10-30 s of simulation on one core)."""
CCT_UPPER = 2.0
"""Longest fault duration tried, s (50 cycles at 50 Hz); a cell surviving it shows "≥ 1 s"."""
CCT_TOL = CCT_TOL_S
"""Width of the final CCT bracket, s."""
FAULT = FaultSpec()
"""The fault whose CCT is mapped (owpp-study's default)."""

CCT_MAPS: dict[str, tuple[str, ...]] = {
    "CCT without a damping controller": ("none",),
    "CCT with the PSS (designed at ◆)": ("pss",),
    "CCT with the lead-lag designed at ◆": ("lead_lag_fixed",),
    "CCT with the lead-lag re-designed in every cell": ("lead_lag_redesigned",),
    "CCT: re-designed minus fixed lead-lag (what adapting gains)": ("lead_lag_redesigned",
                                                                    "lead_lag_fixed"),
    "CCT: PSS minus fixed lead-lag": ("pss", "lead_lag_fixed"),
    "CCT with the neural controller (pre-trained at ◆, learning online)": ("neural",),
    "CCT: neural minus fixed lead-lag (what the paper's adaptation gains)": ("neural",
                                                                           "lead_lag_fixed"),
}
"""The CCT maps offered: label -> the controller (or the pair whose difference is shown)."""


def compute_cct(inputs: DashInputs, x: str, y: str, design: AtlasDesign | None, *,
                neural: bool = False, progress: Callable[[int, int], object] | None = None,
                cancel: Any = None) -> TransientMap:
    """The CCT map around ``inputs`` (pure; raises ``AtlasError``, ``Cancelled``).

    With ``neural`` also the neural controller pre-trained at the design point
    (shipped weights at the Table 1 points, else cached or trained first) learning online.
    """
    controllers = TRANSIENT_MAP_CONTROLLERS + (("neural",) if neural else ())
    return transient_atlas(inputs.params(), inputs.conditions(), inputs.options(), x=x, y=y,
                           n_x=CCT_GRID_N, n_y=CCT_GRID_N, design=design,
                           controllers=controllers, fault=FAULT, tol=CCT_TOL,
                           upper=CCT_UPPER, progress=progress, cancel=cancel)


def has_map(tm: TransientMap, label: str) -> bool:
    """Whether ``tm`` has the controllers map ``label`` needs (the neural ones are optional)."""
    return all(k in tm.controllers for k in CCT_MAPS[label])


def cct_values(tm: TransientMap, label: str) -> np.ndarray:
    """The (n_x, n_y) values of map ``label`` of :data:`CCT_MAPS`, s."""
    keys = CCT_MAPS[label]
    first = tm.cct_s[tm.controllers.index(keys[0])]
    return first if len(keys) == 1 else tm.difference(*keys)


GROWS = "post-fault ζ_min < 0: the oscillation grows after any fault"
"""The hover note of a square whose post-fault equilibrium is small-signal unstable."""


def _notes(tm: TransientMap, label: str) -> np.ndarray:
    """Per cell: "(at least)" where a CCT is only a lower bound (stable at the upper bound), and
    :data:`GROWS` where a controller's post-fault equilibrium is small-signal unstable."""
    keys = CCT_MAPS[label]
    at_upper = np.zeros(tm.feasible.shape, dtype=bool)
    grows = np.zeros(tm.feasible.shape, dtype=bool)
    for k in keys:
        i = tm.controllers.index(k)
        at_upper |= tm.cct_bound[i] == "upper"
        grows |= tm.post_fault_zeta_min[i] < -ZETA_TOL
    text = "(a bound: stable at the search's upper bound)" if len(keys) > 1 else "(at least)"
    bound = np.where(at_upper, text, "")
    both = np.char.add(np.char.add(bound.astype(str), np.where(at_upper & grows, "; ", "")),
                       np.where(grows, GROWS, ""))
    return both.astype(object)


def is_stale(tm_inputs: DashInputs, now: DashInputs, x: str, y: str) -> bool:
    """True when ``now`` differs from the map's inputs in anything but its two axes."""
    moved = [f for f in ("Pw", "Qw", "P", "Vt") if f not in (x, y)]
    same_model = (tm_inputs.params(), tm_inputs.options()) == (now.params(), now.options())
    return not same_model or any(getattr(tm_inputs, f) != getattr(now, f) for f in moved)


def cct_figure(tm: TransientMap, label: str, now: DashInputs, *, x_label: str, y_label: str,
               stale: bool = False) -> dict:
    """The spec of CCT map ``label`` with the current point ``now`` marked."""
    g = tm.grid
    cond = now.conditions()
    difference = len(CCT_MAPS[label]) == 2
    spec = atlas_figure(g.x, g.y, cct_values(tm, label), tm.limit, tm.feasible, x_label=x_label,
                        y_label=y_label, title=label,
                        current=(getattr(cond, g.x_name), getattr(cond, g.y_name)),
                        design=(getattr(tm.design.conditions, g.x_name),
                                getattr(tm.design.conditions, g.y_name)),
                        difference=difference, stale=stale, quantity="CCT", unit="s",
                        sequential_max=None if difference else tm.upper, notes=_notes(tm, label))
    spec["layout"]["meta"] = {"id": "atlas", "map": label, "x": g.x_name, "y": g.y_name}
    return spec


def cct_summary(tm: TransientMap) -> str:
    """Per controller: the median and smallest CCT and the share of cells stable at the bound."""
    rows = [f"| controller | median CCT | smallest CCT | cells stable at {tm.upper:g} s | "
            "post-fault ζ_min < 0 |", "|---|---|---|---|---|"]
    for k, name in enumerate(tm.controllers):
        v = tm.cct_s[k][tm.feasible]
        ok = np.isfinite(v)
        v = v[ok]
        share = float(np.mean(tm.cct_bound[k][tm.feasible] == "upper")) if v.size else float("nan")
        z = tm.post_fault_zeta_min[k][tm.feasible][ok]
        grows = float(np.mean(z < -ZETA_TOL)) if v.size else float("nan")
        med, low = (f"{np.median(v):.3f} s", f"{np.min(v):.3f} s") if v.size else ("—", "—")
        rows.append(f"| {names.ATLAS_CONTROLLERS[name]} | {med} | {low} | {share:.0%} | {grows:.0%} |")
    where = "the infinite bus" if tm.fault.location == "infinite_bus" else "the PCC"
    rows.append(f"\n{tm.feasible.size} cells, {int((~tm.feasible).sum())} infeasible; "
                f"{tm.runs:,} simulations. Fault: three-phase at {where} at {tm.fault.t:g} s; "
                f"a CCT is the longest duration after which the rotor passes its first swing and "
                f"its back swing, to within {tm.tol * 1e3:g} ms; where the post-fault ζ_min < 0 "
                f"the oscillation then grows, whatever the fault.")
    return "\n".join(rows)


@dataclass
class CctHandles:
    """The handles the CCT job drives."""

    status: Any
    progress: Any
    stop: Any
    compute: Any
    neural: Any


class CctJob:
    """The session's CCT map: on request, one at a time, with progress; Stop cancels it.

    Parameters
    ----------
    handles : CctHandles
    worker : owpp_dash.session.worker.LatestWinsWorker
        The session's ``transient`` worker.
    on_done : callable
        Called (on the worker thread) when a new map is stored, to draw it.
    """

    def __init__(self, handles: CctHandles, worker: Any, on_done: Callable[[], None]) -> None:
        self.h = handles
        self.worker = worker
        self.on_done = on_done
        self.map: TransientMap | None = None
        self.inputs: DashInputs | None = None
        self.running = False
        self._lock = threading.Lock()

    def request(self, inputs: DashInputs, x: str, y: str, design: AtlasDesign | None) -> None:
        """Compute the CCT map around ``inputs`` on the worker (a running one is cancelled);
        with the neural controller if its box is ticked."""
        neural = bool(self.h.neural.value)
        pairs = CCT_GRID_N * CCT_GRID_N * (len(TRANSIENT_MAP_CONTROLLERS) + neural)
        self.h.status.content = (f"_CCT map around {inputs.describe()} queued: up to "
                                 f"{expected_runs(pairs, CCT_TOL, CCT_UPPER):,} simulations…_")

        def progress(done: int, total: int) -> None:
            self.h.progress.value = 100.0 * done / max(total, 1)
            self.h.status.content = f"_CCT map: {done:,} of {total:,} simulations…_"

        def job(cancel: threading.Event) -> None:
            # the UI state is set here, not at the request: a job being replaced runs its
            # ``finally`` before the next job starts (LatestWinsWorker's ordering). Only
            # values change (the bar's, the text's), never a control's properties: the page's
            # Stop stays enabled and the bar visible (tests/test_ws_fuzz.py holds them fixed)
            self.h.progress.value = 0.0
            self.running = True
            try:
                if neural:
                    self.h.status.content = ("_CCT map: the neural controller pre-trained at ◆ "
                                             "(shipped or cached weights, else trained first)…_")
                tm = compute_cct(inputs, x, y, design, neural=neural, progress=progress,
                                 cancel=cancel)
            except Cancelled:
                self.h.status.content = "_CCT map stopped; the last complete map (if any) is kept._"
                return
            except ValueError as exc:                     # AtlasError and parameter errors
                log.info("CCT map not computed: %s", exc)
                self.h.status.content = f"**No CCT map here:** {exc}"
                return
            finally:
                self.running = False
            with self._lock:
                self.map, self.inputs = tm, inputs
            self.h.status.content = ""
            self.on_done()

        self.worker.submit(job)

    def stop(self) -> None:
        """Cancel the running map (the Stop button)."""
        self.worker.cancel()

    def latest(self) -> tuple[TransientMap | None, DashInputs | None]:
        """The last complete map and the inputs it was computed for."""
        with self._lock:
            return self.map, self.inputs
