"""The small-signal atlas: ζ_min and the EM eigenvalue of every controller at every cell, batched.

Controllers (:data:`SMALL_SIGNAL_CONTROLLERS`):

- ``none``: the open loop;
- ``pss``: a conventional PSS (:func:`owpp_model.design_pss`) designed once at
  the design point and used unchanged in every cell;
- ``lead_lag_fixed``: the lead-lag designed once at the design point
  (:mod:`owpp_model.atlas.redesign`'s residue design) and used unchanged;
- ``lead_lag_redesigned``: the same design repeated at every cell, the best
  this fixed structure can do at each operating point.

Optional (:data:`OPTIONAL_CONTROLLERS`, not in the default tuple: it needs
pre-trained weights at the design point, shipped for the Table 1 points only):

- ``neural_frozen``: the neural damping controller pre-trained at the design
  point, its weights frozen, linearised at its rest state and closed with the
  plant sampled at its ``Ts`` (:mod:`owpp_model.atlas.neural_frozen`). It is
  the controller's linear behaviour *before* any online learning; the
  learning controller itself is nonlinear and time-varying and has no
  eigenvalues (its place is the transient part of a study).

Everything after the steady states is batched: one complex-step evaluation
for all plant matrices, then per controller one stack of closed-loop matrices
and one call of the eigen kernel on it (and, for the re-design, one per gain
iteration). No Python loop runs over the cells.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..controllers.lead_lag.controller import LeadLagController
from ..controllers.pss import PSSController, design_pss
from ..controllers.sampled_loop import default_delay, delay_samples, s_plane, sampled_loop_matrix, zoh
from ..model.equilibrium import OperatingPoint, solve_operating_point
from ..model.linear import linearize
from ..model.options import ModelOptions
from ..model.params import OperatingConditions, SystemParams
from .grid import AtlasError, CellStates
from .loop import lead_lag_ss, loop_modes, plant_pairs, sampled_loops
from .neural_frozen import FrozenNeural, frozen_loop_modes, frozen_neural
from .redesign import Redesign, redesign_lead_lag

__all__ = ["KNOWN_CONTROLLERS", "OPTIONAL_CONTROLLERS", "SMALL_SIGNAL_CONTROLLERS",
           "AtlasDesign", "SmallSignalMap", "design_controllers", "with_neural",
           "small_signal_map"]

SMALL_SIGNAL_CONTROLLERS: tuple[str, ...] = ("none", "pss", "lead_lag_fixed", "lead_lag_redesigned")
"""The default controllers of the small-signal map, in the order of the result arrays."""

OPTIONAL_CONTROLLERS: tuple[str, ...] = ("neural_frozen", "neural")
"""Controllers a map computes only when asked for (the design needs ``neural=True``).
``neural`` is the same pre-trained controller learning online: it has no eigenvalues, so its
small-signal entries are NaN (its linear behaviour before learning is ``neural_frozen``); it
is for the transient part (fault runs and CCT)."""
NEURAL_CONTROLLERS = frozenset(OPTIONAL_CONTROLLERS)
"""The names that need ``AtlasDesign.neural``."""

KNOWN_CONTROLLERS: tuple[str, ...] = SMALL_SIGNAL_CONTROLLERS + OPTIONAL_CONTROLLERS
"""Every name :func:`small_signal_map` accepts."""


@dataclass(frozen=True)
class AtlasDesign:
    """The controllers designed once at the design point, and the design rules.

    Attributes
    ----------
    conditions : OperatingConditions
        The design point.
    input, output : str
        The lead-lag's pair (default M2 → δ, the paper's).
    zeta : float
        Target damping ratio of the EM mode.
    Tw, u_max, Ts : float
        Washout (s), output limit (input units) and sample period (s) of the lead-lags.
    pss : PSSController
    lead_lag : LeadLagController
        The fixed lead-lag (``design["reached"]`` says whether it met ``zeta``).
    neural : FrozenNeural or None
        The neural controller pre-trained at the design point, frozen and
        linearised (``design_controllers(..., neural=True)``); None otherwise.
    """

    conditions: OperatingConditions
    input: str
    output: str
    zeta: float
    Tw: float
    u_max: float
    Ts: float
    pss: PSSController
    lead_lag: LeadLagController
    neural: FrozenNeural | None = None

    def lead_lag_at(self, K: float, T1: float, T2: float) -> LeadLagController:
        """A lead-lag of this design's structure with gain ``K`` and stages T1/T2 (a re-design)."""
        return LeadLagController(self.input, self.output, float(K), self.Tw, float(T1), float(T2),
                                 self.u_max, self.Ts, Td=self.lead_lag.Td)


@dataclass(frozen=True)
class SmallSignalMap:
    """Small-signal results at ``N`` cells.

    Attributes
    ----------
    controllers : tuple of str
    zeta_min : ndarray, shape (n_controllers, N)
        Smallest damping ratio of all closed-loop modes; NaN where infeasible.
    em : ndarray, complex, shape (n_controllers, N)
        The closed-loop EM eigenvalue, 1/s.
    redesign : Redesign
        The re-designed lead-lag at each cell (NaN where infeasible, and
        everywhere when ``lead_lag_redesigned`` is not among the controllers).
    """

    controllers: tuple[str, ...]
    zeta_min: np.ndarray
    em: np.ndarray
    redesign: Redesign


def _operating_point(params: SystemParams, cond: OperatingConditions, options: ModelOptions
                     ) -> OperatingPoint:
    try:
        return solve_operating_point(params, cond, options)
    except ValueError as exc:
        raise AtlasError(f"the design point ({cond}) has no steady state: {exc}") from None


def design_controllers(params: SystemParams, conditions: OperatingConditions,
                       options: ModelOptions | None = None, *, input: str = "M2",
                       output: str = "delta", zeta: float = 0.15, Tw: float = 10.0,
                       u_max: float = 0.1, Ts: float = 0.01, pss_signal: str = "omega",
                       neural: bool = False) -> AtlasDesign:
    """Design the fixed controllers of an atlas at one operating point.

    With ``neural=True`` also the frozen neural controller: the one
    :func:`owpp_model.controllers.pretrain.pretrained_controller` gives for the
    pair and ``u_max`` at this point (shipped weights at the Table 1 points;
    elsewhere the per-user cache, else a pre-training of some tens of seconds
    whose weights go to that cache), linearised by :func:`frozen_neural`.

    Raises
    ------
    AtlasError
        The design point is infeasible, the pair unknown, or no PSS or
        lead-lag can be designed there (the message says why).
    """
    o = options or ModelOptions()
    if not 0 < zeta < 1:
        raise AtlasError(f"the target damping ratio must lie in (0, 1), got {zeta}")
    op = _operating_point(params, conditions, o)
    lin = linearize(op)
    try:
        pss = design_pss(lin, pss_signal, zeta)
    except ValueError as exc:
        raise AtlasError(f"no PSS can be designed at the design point: {exc}") from None
    try:
        plant = plant_pairs(params, o, op.x0[None], op.u0[None], [(input, output)])
    except ValueError as exc:
        raise AtlasError(f"the lead-lag pair {input} -> {output}: {exc}") from None
    b, c, d = plant.pairs[(input, output)]
    Td = default_delay(input, output)
    rd = redesign_lead_lag(plant.A, b, c, d, loop_modes(plant.A), zeta, Tw, Ts=Ts, Td=Td)
    if rd.errors[0]:
        raise AtlasError(f"no lead-lag {input} -> {output} can be designed at the design point: "
                         f"{rd.errors[0]}")
    ll = LeadLagController(input, output, float(rd.K[0]), Tw, float(rd.T1[0]), float(rd.T2[0]),
                           u_max, Ts, Td=Td)
    ll.design = {"method": "atlas residue", "target_zeta": zeta, "reached": bool(rd.reached[0])}
    fz = _frozen(params, op, input, output, u_max) if neural else None
    return AtlasDesign(conditions, input, output, zeta, Tw, u_max, Ts, pss, ll, fz)


def _frozen(params: SystemParams, op: OperatingPoint, input: str, output: str, u_max: float
            ) -> FrozenNeural:
    """The pre-trained neural controller at ``op``, frozen and linearised."""
    from ..controllers.pretrain import pretrained_controller  # torch: only when asked for

    try:
        ctrl = pretrained_controller(params, op, output=output, input=input, u_max=u_max)
    except ValueError as exc:
        raise AtlasError(f"no neural controller {input} -> {output} can be pre-trained at the "
                         f"design point: {exc}") from None
    return frozen_neural(ctrl)


def with_neural(design: AtlasDesign, params: SystemParams, options: ModelOptions | None = None
                ) -> AtlasDesign:
    """``design`` with its neural controller (pre-trained at its design point if not cached).

    Raises
    ------
    AtlasError
        The design point has no steady state or no neural controller can be pre-trained there.
    """
    if design.neural is not None:
        return design
    op = _operating_point(params, design.conditions, options or ModelOptions())
    return dataclasses.replace(design, neural=_frozen(params, op, design.input, design.output,
                                                      design.u_max))


def _sampled(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, ctrl):
    """The modes of the sampled, delayed loops of one fixed lead-lag or PSS at every cell."""
    Phi, Gamma = zoh(A, b, ctrl.Ts)
    Ad, Bd, Cd, Dd = ctrl.discrete_ss()
    M = sampled_loop_matrix(Phi, Gamma, c, d, Ad, Bd, Cd, Dd, delay_samples(ctrl.Td, ctrl.Ts))
    return loop_modes(M, to_s=lambda z: s_plane(z, ctrl.Ts))


def small_signal_map(params: SystemParams, options: ModelOptions, states: CellStates,
                     design: AtlasDesign,
                     controllers: tuple[str, ...] = SMALL_SIGNAL_CONTROLLERS) -> SmallSignalMap:
    """ζ_min and the EM eigenvalue of each controller at each cell.

    Parameters
    ----------
    params, options
    states : CellStates
        The cells' steady states (:func:`owpp_model.atlas.grid.solve_cells`).
    design : AtlasDesign
    controllers : tuple of str
        Names of :data:`KNOWN_CONTROLLERS` (``neural_frozen`` needs ``design.neural``).

    Returns
    -------
    SmallSignalMap
    """
    bad = [c for c in controllers if c not in KNOWN_CONTROLLERS]
    if bad:
        raise AtlasError(f"unknown controller {bad[0]!r}; the small-signal map knows "
                         f"{', '.join(KNOWN_CONTROLLERS)}")
    wanted = sorted(NEURAL_CONTROLLERS.intersection(controllers))
    if wanted and design.neural is None:
        raise AtlasError(f"the controller {wanted[0]!r} needs a design with the neural controller: "
                         "design_controllers(..., neural=True) or with_neural(design, ...)")
    N = states.ok.size
    zeta_min = np.full((len(controllers), N), np.nan)
    em = np.full((len(controllers), N), complex(np.nan, np.nan))
    K, T1, T2 = (np.full(N, np.nan) for _ in range(3))
    reached, errors = np.zeros(N, dtype=bool), ["" for _ in range(N)]
    idx = np.flatnonzero(states.ok)
    if not idx.size:
        return SmallSignalMap(tuple(controllers), zeta_min, em, Redesign(K, T1, T2, reached, tuple(errors)))
    pss, pair = design.pss, (design.input, design.output)
    plant = plant_pairs(params, options, states.x0[idx], states.u0[idx],
                        [pair, (pss.input, pss.output)])
    A = plant.A
    open_loop = loop_modes(A)
    b, c, d = plant.pairs[pair]
    rd = None
    if "lead_lag_redesigned" in controllers:
        rd = redesign_lead_lag(A, b, c, d, open_loop, design.zeta, design.Tw, Ts=design.Ts,
                               Td=design.lead_lag.Td)
        K[idx], T1[idx], T2[idx], reached[idx] = rd.K, rd.T1, rd.T2, rd.reached
        for k, e in zip(idx, rd.errors, strict=True):
            errors[k] = e
    rd_all = Redesign(K, T1, T2, reached, tuple(errors))
    for i, name in enumerate(controllers):
        modes = _modes(name, plant, pair, design, open_loop, rd)
        if modes is not None:
            zeta_min[i, idx], em[i, idx] = modes.zeta_min, modes.em
    return SmallSignalMap(tuple(controllers), zeta_min, em, rd_all)


def _modes(name: str, plant, pair: tuple[str, str], design: AtlasDesign, open_loop,
           rd: Redesign | None):
    """The closed-loop modes of controller ``name`` at every cell of ``plant`` (None: no
    eigenvalues, the online-learning ``neural``)."""
    A = plant.A
    b, c, d = plant.pairs[pair]
    pss = design.pss
    if name == "none":
        return open_loop
    if name == "pss":
        return _sampled(A, *plant.pairs[(pss.input, pss.output)], pss)
    if name == "lead_lag_fixed":
        return _sampled(A, b, c, d, design.lead_lag)
    if name == "neural_frozen":
        return frozen_loop_modes(A, b, c, d, design.neural)
    if name == "neural":               # learning online: no eigenvalues (NaN stays)
        return None
    assert rd is not None
    stages = np.stack([np.stack([rd.T1, rd.T2], -1)] * 2, axis=1)
    ok = np.isfinite(rd.K)
    nd = delay_samples(design.lead_lag.Td, design.Ts)
    size = A.shape[1] + 3 + 1 + nd
    M = np.full((A.shape[0], size, size), np.nan)
    if ok.any():
        Phi, Gamma = zoh(A[ok], b[ok], design.Ts)
        M[ok] = sampled_loops(Phi, Gamma, c[ok], d[ok], *lead_lag_ss(rd.K[ok], design.Tw, stages[ok]),
                              design.Ts, nd)
    return loop_modes(M, to_s=lambda z: s_plane(z, design.Ts))
