"""One chunk of an atlas study: a few cells, every controller, small-signal and (optionally) transient.

:func:`compute_chunk` is what a local process or a Dask worker runs. It is a
pure function of its :class:`ChunkTask` (spec, grid, the controllers designed
once, the cell indices), so the same chunk gives the same bits wherever it
runs. The transient part goes through
:func:`owpp_model.atlas.transient.run_batched` (the batched simulator, one
integrator call for all the metrics runs of the chunk) and
:func:`~owpp_model.atlas.transient.critical_clearing_times` (one call per
bisection step); ``run_many=run_each`` gives the same bits from single runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..atlas.grid import AtlasGrid, solve_cells
from ..atlas.post_fault import post_fault_zeta_min
from ..atlas.small_signal import AtlasDesign, SmallSignalMap, small_signal_map
from ..atlas.transient import TRANSIENT_KEYS, RunMany, critical_clearing_times, run_batched
from ..model.equilibrium import solve_operating_point
from .spec import StudySpec

__all__ = ["CELL_VARIABLES", "CONTROLLER_VARIABLES", "ChunkTask", "compute_chunk"]

CELL_VARIABLES: dict[str, tuple[str, str]] = {
    "feasible": ("", "a steady state exists"),
    "limit": ("", "the limit that makes the cell infeasible (short name, '' where feasible)"),
    "error": ("", "the operating-point solver's message ('' where feasible)"),
    "ll_K": ("input unit per output unit", "gain of the lead-lag re-designed at the cell"),
    "ll_T1": ("s", "lead time constant of the re-designed lead-lag (two stages)"),
    "ll_T2": ("s", "lag time constant of the re-designed lead-lag (two stages)"),
    "ll_reached": ("", "the re-design reached the target EM damping with all modes stable"),
    "ll_error": ("", "why no lead-lag can be designed at the cell ('' otherwise)"),
}
"""Per-cell variables: name -> (units, long name)."""

CONTROLLER_VARIABLES: dict[str, tuple[str, str]] = {
    "zeta_min": ("1", "smallest damping ratio of all closed-loop modes"),
    "em_re": ("1/s", "real part of the closed-loop EM eigenvalue"),
    "em_im": ("rad/s", "imaginary part of the closed-loop EM eigenvalue"),
    "synchronism": ("1", "1 if the machine stays in synchronism through the study fault to t_end, 0 "
                         "if not (depends on the window where post_fault_zeta_min < 0)"),
    "transient_stable": ("1", "1 if the study fault's run passes the first swing and the back swing "
                              "after clearing, 0 if not, NaN if the window ends before the first"),
    "swing_t_s": ("s", "when transient_stable was decided (the back swing's extremum, the stop, "
                       "or the end of the run)"),
    "itae_omega": ("pu s2", "ITAE of the speed deviation, integral of t |dw| dt"),
    "peak_ddelta_deg": ("degree", "peak rotor-angle excursion |d delta|"),
    "time_at_limit_s": ("s", "time the controller's command spent clipped at a limit"),
    "cct_s": ("s", "critical clearing time of the study fault: the longest duration that is "
                   "transiently stable (first swing and back swing; bisection, see cct_tol_s)"),
    "cct_undecided": ("1", "runs of the CCT search that the window could not decide (counted as "
                           "not stable; 0 when t_end holds every back swing)"),
    "post_fault_zeta_min": ("1", "smallest damping ratio of the post-fault equilibrium's closed loop "
                                 "(the pre-fault point; for neural: its frozen linearisation)"),
    "cct_bound": ("", "'upper': stable at the search's upper bound (CCT at least cct_s); "
                      "'lower': unstable at the tolerance; '' otherwise"),
    "status": ("", "status of the metrics run (ok, pole_slip, diverged, ...)"),
}
"""Per-controller, per-cell variables: name -> (units, long name); those of
:data:`TRANSIENT_VARIABLES` only with the transient part."""

TRANSIENT_VARIABLES = ("synchronism", "transient_stable", "swing_t_s", "itae_omega",
                       "peak_ddelta_deg", "time_at_limit_s", "cct_s", "cct_bound", "cct_undecided",
                       "post_fault_zeta_min", "status")


@dataclass(frozen=True)
class ChunkTask:
    """Everything one chunk needs (picklable, sent to the worker as it is)."""

    spec: StudySpec
    grid: AtlasGrid
    design: AtlasDesign
    index: int
    cells: np.ndarray


def _controller(name: str, design: AtlasDesign, ss: SmallSignalMap, k: int):
    """The controller object of ``name`` at chunk cell ``k`` (None: none, or no design there)."""
    if name == "pss":
        return design.pss
    if name == "lead_lag_fixed":
        return design.lead_lag
    if name == "neural_frozen":   # the pre-trained weights, learning off
        return design.neural.controller()
    if name == "neural":          # the same weights, learning online (the paper's controller)
        return design.neural.online()
    if name == "lead_lag_redesigned":
        rd = ss.redesign
        return design.lead_lag_at(rd.K[k], rd.T1[k], rd.T2[k]) if math.isfinite(rd.K[k]) else False
    return None


def _transient(task: ChunkTask, ok: np.ndarray, ss: SmallSignalMap,
               run_many: RunMany = run_batched) -> dict[str, np.ndarray]:
    """Metrics run and CCT per controller and feasible cell (NaN and '' elsewhere).

    All the runs of one step go through one ``run_many`` call (the metrics runs,
    then each bisection step): by default :func:`run_batched`, one integrator call each.
    """
    spec, n_c, N = task.spec, len(task.spec.controllers), task.cells.size
    out = {k: np.full((n_c, N), np.nan) for k in (*TRANSIENT_KEYS, "cct_s", "cct_undecided")}
    bound = np.full((n_c, N), "", dtype=object)
    status = np.full((n_c, N), "", dtype=object)
    conds = task.grid.conditions(task.cells)
    scenario = spec.fault.scenario(spec.params.f0)
    where, jobs = [], []
    for k in np.flatnonzero(ok):
        op = solve_operating_point(spec.params, conds[k], spec.options)
        for i, name in enumerate(spec.controllers):
            ctrl = _controller(name, task.design, ss, k)
            if ctrl is False:
                status[i, k] = "no_design"
            else:
                where.append((i, k))
                jobs.append((op, ctrl))
    cells = run_many([(op, scenario, ctrl) for op, ctrl in jobs])
    ccts = critical_clearing_times(jobs, spec.fault, tol=spec.cct_tol, upper=spec.cct_upper,
                                   run_many=run_many)
    for (i, k), cell, cct in zip(where, cells, ccts, strict=True):
        for key in TRANSIENT_KEYS:
            out[key][i, k] = cell[key]
        status[i, k] = cell["status"]
        out["cct_s"][i, k], bound[i, k] = cct["cct_s"], cct["cct_bound"]
        out["cct_undecided"][i, k] = cct["cct_undecided"]
    out["cct_bound"], out["status"] = bound.astype(str), status.astype(str)
    return out


def compute_chunk(task: ChunkTask, run_many: RunMany = run_batched) -> tuple[int, dict[str, np.ndarray]]:
    """Compute one chunk: ``(index, arrays)``, arrays per cell (N,) or per controller and cell (C, N).

    ``run_many`` runs the transient part's simulations (default :func:`run_batched`;
    :func:`~owpp_model.atlas.transient.run_each` is the single-run reference, same results).
    """
    spec = task.spec
    states = solve_cells(spec.params, spec.options, task.grid.conditions(task.cells))
    ss = small_signal_map(spec.params, spec.options, states, task.design, spec.controllers)
    rd = ss.redesign
    out = {"feasible": states.ok, "limit": np.array(states.limits, dtype=str),
           "error": np.array(states.errors, dtype=str), "ll_K": rd.K, "ll_T1": rd.T1,
           "ll_T2": rd.T2, "ll_reached": rd.reached, "ll_error": np.array(rd.errors, dtype=str),
           "zeta_min": ss.zeta_min, "em_re": ss.em.real.copy(), "em_im": ss.em.imag.copy()}
    if spec.transient:
        out.update(_transient(task, states.ok, ss, run_many))
        out["post_fault_zeta_min"] = post_fault_zeta_min(spec.params, spec.options, states,
                                                         task.design, ss)
    return task.index, out
