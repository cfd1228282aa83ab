"""Which input-output pair to give a damping controller (pure, no GUI).

:func:`best_pair` walks the pair ranking of :func:`owpp_model.selection.rank_pairs`
best first and returns the first pair that can act on the EM mode (a non-zero
residue) and, when a target damping ratio is given, whose lead-lag controller
designed on the linear model reaches that target with every closed-loop mode
stable. The geometric ranking alone depends on units and state coordinates;
a working controller does not.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from owpp_model.controllers.design import design_lead_lag
from owpp_model.linear import LinearModel
from owpp_model.selection import PairRanking

__all__ = ["PairChoice", "NoSuitablePairError", "best_pair", "RESIDUE_RTOL"]

RESIDUE_RTOL = 1e-9
"""A pair acts on the mode when ``|R_ij| > RESIDUE_RTOL * max |R|``."""


class PairChoice(NamedTuple):
    """The chosen pair.

    Attributes
    ----------
    input : str
        Actuator (a name of ``lin.inputs``).
    output : str
        Measured signal (a name of ``lin.outputs``).
    rank : int
        The pair's 1-based place in the ranking.
    """

    input: str
    output: str
    rank: int


class NoSuitablePairError(ValueError):
    """No pair of the ranking acts on the EM mode (or reaches the target ζ)."""


def best_pair(lin: LinearModel, ranking: PairRanking, zeta: float | None = None) -> PairChoice:
    """The best-ranked (input, output) pair that can damp the EM mode.

    Parameters
    ----------
    lin : owpp_model.LinearModel
        The linear model the lead-lag is designed on (used only with ``zeta``).
    ranking : owpp_model.selection.PairRanking
        The pairs, best first.
    zeta : float, optional
        Target EM damping ratio (dimensionless). If given, also require that
        ``design_lead_lag(lin, input, output, zeta).design["reached"]``.

    Returns
    -------
    PairChoice
        ``(input, output, rank)``.

    Raises
    ------
    NoSuitablePairError
        If every pair has a zero residue (no input can act on the mode), or,
        with ``zeta``, no pair's lead-lag reaches the target.
    """
    r = ranking
    scale = float(np.max(r.residue_abs)) if r.residue_abs.size else 0.0
    acting = [(k, pair) for k, (pair, mag) in enumerate(zip(r.pairs, r.residue_abs, strict=True))
              if mag > RESIDUE_RTOL * max(scale, 1e-300)]
    if not acting:
        raise NoSuitablePairError("no input-output pair acts on the EM mode (all residues are "
                                  "zero)")
    if zeta is None:
        k, (inp, out) = acting[0]
        return PairChoice(inp, out, k + 1)
    for k, (inp, out) in acting:
        if design_lead_lag(lin, input=inp, output=out, zeta=zeta).design["reached"]:
            return PairChoice(inp, out, k + 1)
    raise NoSuitablePairError(f"no input-output pair reaches the EM damping target ζ = {zeta:g} "
                              "with a lead-lag controller at this operating point")
