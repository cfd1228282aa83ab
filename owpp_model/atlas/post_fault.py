"""Small-signal stability of the post-fault equilibrium with each controller: ζ_min of its loop.

The atlas's fault is a bolted three-phase fault that is cleared without
tripping a line, so the post-fault network is the pre-fault one and the
post-fault equilibrium is the cell's pre-fault operating point. Whether an
oscillation around it decays after the fault is therefore the cell's
small-signal question, asked of the closed loop with the controller:
ζ_min < 0 means that every fault, however short, is followed by a growing
oscillation, and a long enough window ends it in a pole slip, whatever the
first swing did (:mod:`owpp_model.atlas.swing`, ``docs/atlas.md``).

:func:`post_fault_zeta_min` is the one place where that ζ_min is computed:
the closed loop as it runs, sampled and delayed (the plant linearised at the cell
and held over ``Ts``, the lead-lag or PSS in its Tustin realisation with its
measurement delay, :mod:`owpp_model.controllers.sampled_loop`), which is what the
small-signal map computes (equal to the one-cell
:func:`~owpp_model.controllers.sampled_loop.sampled_loop` to 1e-10,
``tests/test_atlas.py``; the neural controller's frozen linearisation is the
sampled loop too, :mod:`.neural_frozen`).

Per controller:

- ``none``, ``pss``, ``lead_lag_fixed``, ``lead_lag_redesigned``: the
  small-signal map's ζ_min (NaN where no re-design exists);
- ``neural`` (learning online) has no eigenvalues of its own: its weights at
  the post-fault instant depend on what it learnt during the fault. What is
  reported is the ζ_min of its *frozen* linearisation (the pre-trained weights,
  as ``neural_frozen``): the post-fault loop before any learning;
- ``neural_frozen``: that same ζ_min.
"""

from __future__ import annotations

import numpy as np

from ..model.options import ModelOptions
from ..model.params import SystemParams
from .grid import CellStates
from .small_signal import AtlasDesign, SmallSignalMap, small_signal_map

__all__ = ["POST_FAULT_LOOP", "post_fault_zeta_min"]

POST_FAULT_LOOP = "sampled"
"""Which closed loop :func:`post_fault_zeta_min` solves: ``"sampled"``, the sampled, delayed
loop that runs, for every controller."""


def post_fault_zeta_min(params: SystemParams, options: ModelOptions, states: CellStates,
                        design: AtlasDesign, ss: SmallSignalMap) -> np.ndarray:
    """ζ_min of the post-fault equilibrium's closed loop, per controller of ``ss`` and cell.

    Parameters
    ----------
    params, options
        The system.
    states : CellStates
        The cells' steady states (the post-fault equilibria).
    design : AtlasDesign
        The controllers (``design.neural`` needed when ``neural`` is among ``ss.controllers``).
    ss : SmallSignalMap
        The small-signal map of the same cells and controllers.

    Returns
    -------
    ndarray, shape (n_controllers, N)
        Smallest damping ratio of all modes of the post-fault closed loop (dimensionless);
        NaN where infeasible or no design exists.
    """
    out = np.array(ss.zeta_min, dtype=float, copy=True)
    names = list(ss.controllers)
    if "neural" in names:
        if "neural_frozen" in names:
            frozen = ss.zeta_min[names.index("neural_frozen")]
        else:
            frozen = small_signal_map(params, options, states, design, ("neural_frozen",)).zeta_min[0]
        out[names.index("neural")] = frozen
    return out
