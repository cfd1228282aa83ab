"""The transient atlas in one call, in memory, with progress and cancellation: what a live
view (the dashboard's *Atlas* tab) asks for.

:func:`transient_atlas` computes, on a grid around a base point, per
controller and cell what a ``owpp-study --transient`` chunk computes (one
fault run's metrics and the critical clearing time by bisection,
``docs/atlas.md``), by calling the study's own :func:`owpp_model.study.chunk.compute_chunk`
on a single chunk holding every cell: the numbers are the study's.

The runs go through :func:`cancellable_runs`, a :data:`~owpp_model.atlas.transient.RunMany`
that feeds :func:`~owpp_model.atlas.transient.run_batched` in parts of at most
``part`` runs, reports progress after each part and checks a cancel event
before each. Splitting a step into parts does not change a result: every run
of a batch is independent of the others (``tests/test_batched.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..model.options import ModelOptions
from ..model.params import OperatingConditions, SystemParams
from ..simulation.result import Cancelled
from .grid import AtlasError, AtlasGrid, atlas_grid
from .small_signal import NEURAL_CONTROLLERS, AtlasDesign, design_controllers, with_neural
from .transient import CCT_TOL_S, CCT_UPPER_S, FaultSpec, Job, RunMany, run_batched

__all__ = ["TRANSIENT_MAP_CONTROLLERS", "TransientMap", "cancellable_runs", "expected_runs",
           "transient_atlas"]

TRANSIENT_MAP_CONTROLLERS: tuple[str, ...] = ("none", "pss", "lead_lag_fixed", "lead_lag_redesigned")
"""The controllers of the transient map, as :data:`~owpp_model.atlas.SMALL_SIGNAL_CONTROLLERS`."""


@dataclass(frozen=True)
class TransientMap:
    """A transient atlas on its grid (``n_c`` controllers, ``n_x`` × ``n_y`` cells).

    Attributes
    ----------
    grid : AtlasGrid
    design : AtlasDesign
    fault : FaultSpec
    tol, upper : float
        The CCT search's tolerance and upper bound, s.
    controllers : tuple of str
    feasible : ndarray of bool, shape (n_x, n_y)
    limit : ndarray of str, shape (n_x, n_y)
        Short limit name of each infeasible cell (``""`` where feasible).
    cct_s : ndarray, shape (n_c, n_x, n_y)
        Critical clearing time, s: the longest fault that is transiently stable (first swing
        and back swing, :mod:`owpp_model.atlas.swing`); NaN where infeasible or no design exists.
    cct_bound : ndarray of str, shape (n_c, n_x, n_y)
        ``"upper"`` where the machine survives a fault of ``upper`` (the CCT is at
        least that), ``"lower"`` where it does not survive one of ``tol``, else ``""``.
    synchronism : ndarray, shape (n_c, n_x, n_y)
        1.0 where the run with the study fault (``fault.cycles`` long) keeps
        synchronism to ``fault.t_end``, 0.0 where not, NaN where not run (window-dependent).
    transient_stable : ndarray, shape (n_c, n_x, n_y)
        1.0 where that run is transiently stable, 0.0 where not, NaN where undecided or not run.
    swing_t_s : ndarray, shape (n_c, n_x, n_y)
        When that run's ``transient_stable`` was decided, s (:func:`~owpp_model.atlas.swing.swing_verdict`).
    cct_undecided : ndarray, shape (n_c, n_x, n_y)
        Runs of the CCT search the window could not decide (0 where the window holds them).
    post_fault_zeta_min : ndarray, shape (n_c, n_x, n_y)
        ζ_min of the post-fault equilibrium's closed loop (:mod:`owpp_model.atlas.post_fault`);
        < 0: every fault is followed by a growing oscillation.
    itae_omega, peak_ddelta_deg, time_at_limit_s : ndarray, shape (n_c, n_x, n_y)
        That run's ITAE of Δω (pu·s²), peak |Δδ| (°) and time at the actuator limit (s).
    runs : int
        Simulations done.
    """

    grid: AtlasGrid
    design: AtlasDesign
    fault: FaultSpec
    tol: float
    upper: float
    controllers: tuple[str, ...]
    feasible: np.ndarray
    limit: np.ndarray
    cct_s: np.ndarray
    cct_bound: np.ndarray
    synchronism: np.ndarray
    itae_omega: np.ndarray
    peak_ddelta_deg: np.ndarray
    time_at_limit_s: np.ndarray
    runs: int
    transient_stable: np.ndarray
    swing_t_s: np.ndarray
    cct_undecided: np.ndarray
    post_fault_zeta_min: np.ndarray

    def difference(self, a: str, b: str) -> np.ndarray:
        """CCT of controller ``a`` minus that of ``b``, s, shape (n_x, n_y)."""
        i, j = self.controllers.index(a), self.controllers.index(b)
        return self.cct_s[i] - self.cct_s[j]


def bisection_steps(tol: float, upper: float) -> int:
    """Midpoint steps after the upper-bound run: halvings of ``upper`` until ≤ ``tol``."""
    return max(0, math.ceil(math.log2(upper / tol) - 1e-12))


def expected_runs(pairs: int, tol: float, upper: float, searching: int | None = None) -> int:
    """Simulations a map of ``pairs`` (cell, controller) pairs takes.

    One metrics run and one upper-bound run per pair, then
    :func:`bisection_steps` runs per pair that is not transiently stable at the upper
    bound (``searching``; None: all of them, the most it can take).
    """
    searching = pairs if searching is None else searching
    return 2 * pairs + bisection_steps(tol, upper) * searching


def cancellable_runs(pairs: int, tol: float, upper: float, *, part: int = 256,
                     progress: Callable[[int, int], object] | None = None,
                     cancel: object | None = None, run_many: RunMany = run_batched) -> RunMany:
    """A :data:`RunMany` for a map of ``pairs`` pairs that reports progress and can be cancelled.

    Parameters
    ----------
    pairs : int
        (cell, controller) pairs of the map (the number of jobs of its first call).
    tol, upper : float
        The CCT search's, s (for the estimate of the total).
    part : int
        Largest number of runs given to ``run_many`` at once (>= 1).
    progress : callable, optional
        ``progress(done, total)`` after each part: simulations done and the
        total expected (exact once the upper-bound step is done, until then
        the most it can be).
    cancel : object with ``is_set()``, optional
        Checked before each part; when set, :class:`~owpp_model.simulation.result.Cancelled`
        is raised.
    run_many : callable
        The runner of each part (default :func:`run_batched`).
    """
    if not (isinstance(part, int) and part >= 1):
        raise AtlasError(f"part must be a whole number of runs >= 1, got {part!r}")
    state = {"done": 0, "calls": 0, "total": expected_runs(pairs, tol, upper)}

    def run(jobs: Sequence[Job]) -> list[dict]:
        jobs = list(jobs)
        state["calls"] += 1
        out: list[dict] = []
        for a in range(0, len(jobs), part):
            if cancel is not None and cancel.is_set():
                raise Cancelled(f"transient atlas cancelled after {state['done']} simulations")
            out.extend(run_many(jobs[a:a + part]))
            state["done"] += len(jobs[a:a + part])
            if progress is not None:
                progress(state["done"], max(state["total"], state["done"]))
        if state["calls"] == 2 and progress is not None:   # the upper-bound step: now exact
            searching = sum(r["transient_stable"] != 1.0 for r in out)
            state["total"] = state["done"] + bisection_steps(tol, upper) * searching
            progress(state["done"], state["total"])
        return out

    return run


def transient_atlas(params: SystemParams, base: OperatingConditions,
                    options: ModelOptions | None = None, *, x: str = "Pw", y: str = "P",
                    n_x: int = 12, n_y: int = 12, x_range: tuple[float, float] | None = None,
                    y_range: tuple[float, float] | None = None, design: AtlasDesign | None = None,
                    controllers: tuple[str, ...] = TRANSIENT_MAP_CONTROLLERS,
                    fault: FaultSpec | None = None, tol: float = CCT_TOL_S,
                    upper: float = CCT_UPPER_S, zeta: float = 0.15, part: int = 256,
                    progress: Callable[[int, int], object] | None = None,
                    cancel: object | None = None) -> TransientMap:
    """CCT and fault-run metrics of each controller over a grid around ``base``.

    Parameters
    ----------
    params, base, options
        The system, the base point (the conditions not stepped), the options.
    x, y, n_x, n_y, x_range, y_range
        The grid, as :func:`owpp_model.atlas.atlas_grid`.
    design : AtlasDesign, optional
        The fixed controllers (e.g. those of a small-signal map); default
        designed at ``base`` with target ``zeta`` (M2 → δ lead-lag, Δω PSS).
        With ``neural`` or ``neural_frozen`` among ``controllers`` the neural
        controller is added to it (pre-trained at its design point, shipped
        or cached weights, else trained: tens of seconds).
    controllers : tuple of str
        Of :data:`TRANSIENT_MAP_CONTROLLERS`, and ``neural`` (pre-trained at the
        design point, learning online) or ``neural_frozen`` (learning off).
    fault : FaultSpec, optional
        Default :class:`FaultSpec()`: 7 cycles at the infinite bus at 1 s, 10 s runs.
    tol, upper : float
        The CCT search's tolerance and upper bound, s (as ``owpp-study``'s
        ``--cct-tol``, ``--cct-upper``).
    part, progress, cancel
        As :func:`cancellable_runs`.

    Returns
    -------
    TransientMap

    Raises
    ------
    AtlasError
        A bad grid or a base point where no design exists.
    StudyArgumentError
        (a ValueError) for a controller, fault, tolerance or bound out of range,
        naming it as ``owpp-study`` would.
    Cancelled
        When ``cancel`` was set.
    """
    from ..study.chunk import ChunkTask, compute_chunk  # the study imports the atlas
    from ..study.spec import StudySpec

    o = options or ModelOptions()
    fault = fault or FaultSpec()
    grid = atlas_grid(params, base, o, x=x, y=y, n_x=n_x, n_y=n_y, x_range=x_range, y_range=y_range)
    spec = StudySpec(x=x, y=y, n_x=n_x, n_y=n_y, x_range=(float(grid.x[0]), float(grid.x[-1])),
                     y_range=(float(grid.y[0]), float(grid.y[-1])), base=base,
                     controllers=tuple(controllers), zeta=zeta, transient=True, fault=fault,
                     cct_tol=tol, cct_upper=upper, chunk_cells=grid.x.size * grid.y.size,
                     params=params, options=o).check()
    design = design or design_controllers(params, base, o, zeta=zeta)
    if NEURAL_CONTROLLERS.intersection(spec.controllers):
        design = with_neural(design, params, o)
    cells = np.arange(grid.x.size * grid.y.size)
    runner = cancellable_runs(cells.size * len(spec.controllers), tol, upper, part=part,
                              progress=progress, cancel=cancel)
    calls = {"runs": 0}

    def counted(jobs: Sequence[Job]) -> list[dict]:
        calls["runs"] += len(jobs)
        return runner(jobs)

    _, out = compute_chunk(ChunkTask(spec, grid, design, 0, cells), run_many=counted)
    shape = grid.shape
    per = (-1,) + shape
    return TransientMap(grid, design, fault, tol, upper, spec.controllers,
                        out["feasible"].reshape(shape), out["limit"].reshape(shape),
                        out["cct_s"].reshape(per), out["cct_bound"].reshape(per),
                        out["synchronism"].reshape(per), out["itae_omega"].reshape(per),
                        out["peak_ddelta_deg"].reshape(per), out["time_at_limit_s"].reshape(per),
                        calls["runs"], out["transient_stable"].reshape(per),
                        out["swing_t_s"].reshape(per), out["cct_undecided"].reshape(per),
                        out["post_fault_zeta_min"].reshape(per))
